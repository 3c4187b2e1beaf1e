"""What a scene asks of the passes beyond their parameters. The frame graph is wired with
these: shader variants are chosen from them, and a frame whose features differ from its
graph's gets a new graph."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# bits of LIGHT_PATHS (shaders/common/scene.glsl)
PATH_POINT, PATH_SPHERE, PATH_RECT, PATH_DISK, PATH_CYLINDER = 1, 2, 4, 8, 16
PATH_SHAPING, PATH_IES, PATH_RECT_TEXTURE, PATH_WEIGHTED, PATH_COAT = 32, 64, 128, 256, 512
ALL_PATHS = 1023


@dataclass(frozen=True)
class SceneFeatures:
    """None instead of these while a pipeline is validated without a scene: passes then
    declare everything they might need."""

    extended_gbuffer: bool = False  # a material textures an input the lean G-buffer lacks
    casting_lights: bool = False  # a light asks for shadows: shading passes compile lookups in
    # a CylinderLight asks for shadows: the lookups compile its back-projection in (TUBE_SHADOWS
    # in shaders/common/shadows.glsl, a cost every other scene is spared); True without a scene
    shadowed_tubes: bool = True
    # the pipeline has no pass that draws transparent surfaces, so every pass that draws the
    # scene draws them opaque (and they cast shadows)
    transparent_opaque: bool = False
    # which code paths of the light loops the scene's lights and materials take (LIGHT_PATHS in
    # shaders/common/scene.glsl; light_paths below): the others are compiled out
    light_paths: int = ALL_PATHS
    domes: bool = False  # a DomeLight emits: the dome's visibility maps can exist
    # each light's path and authored group (the scene's light order), and the domes' group
    # (None: no dome lights the scene): the light-group AOVs passes offer (light_groups below)
    light_names: tuple[str, ...] = ()
    light_tags: tuple[str, ...] = ()
    dome_group: str | None = None
    # the AOVs the graph is wired for (set by the wiring): shading passes add the outputs of
    # their lobe and light-group AOVs only when one is asked for. Not compared: a frame's
    # features are compared with its graph's, which already reads the render's AOVs
    aovs: frozenset[str] = field(default=frozenset(), compare=False)

    def light_groups(self, per_light: bool):
        """The scene's light groups (usdrender.scene.light_groups)."""
        from usdrender.scene.light_groups import light_groups

        return light_groups(self.light_names, self.light_tags, self.dome_group, per_light)


def needs_extended(scene) -> bool:
    """Whether a material reads per pixel (a texture, a primvar) an input the lean G-buffer
    targets do not hold."""
    from usdrender.scene.materials import EXTENDED_INPUTS

    return any(m.per_pixel(name) for m in scene.materials for name in EXTENDED_INPUTS)


def light_paths(scene) -> int:
    """The LIGHT_PATHS bits the scene needs. llvmpipe runs both sides of every branch (masked),
    so the code of a light kind, the shaping, the IES lookup or the clearcoat lobe costs every
    light of every pixel even where no light or material takes it: a path no light or
    material can take is left out of the programs (the picture is the same)."""
    from usdrender.scene.types import CYLINDER, DISK, NO_CONE, RECT, SPHERE

    lights = scene.lights
    kind = lights.kind
    bits = 0
    if len(kind):
        sphere = kind == SPHERE
        bits |= PATH_POINT * bool((sphere & (lights.radius <= 0.0)).any())
        bits |= PATH_SPHERE * bool((sphere & (lights.radius > 0.0)).any())
        bits |= PATH_RECT * bool((kind == RECT).any()) | PATH_DISK * bool((kind == DISK).any())
        bits |= PATH_CYLINDER * bool((kind == CYLINDER).any())
        ies = lights.ies >= 0
        shaped = (lights.cone[:, 0] < NO_CONE) | (lights.focus > 0.0) | ies
        bits |= PATH_SHAPING * bool(shaped.any()) | PATH_IES * bool(ies.any())
        bits |= PATH_RECT_TEXTURE * bool(((kind == RECT) & (lights.texture >= 0)).any())
        weighted = (lights.diffuse != 1.0) | (lights.specular != 1.0)
        bits |= PATH_WEIGHTED * bool(weighted.any())
    if any(m.clearcoat > 0.0 or m.per_pixel("clearcoat") for m in scene.materials):
        bits |= PATH_COAT
    return bits


def scene_features(scene, draws_transparent: bool) -> SceneFeatures:
    """``draws_transparent``: the pipeline has a pass that draws transparent surfaces."""
    from usdrender.scene.types import CYLINDER

    enabled = scene.lights.shadow_enable
    casting = np.zeros(len(scene.lights.kind), bool) if enabled is None else enabled > 0.0
    domes = [d for d in scene.domes if d.emits]
    return SceneFeatures(extended_gbuffer=needs_extended(scene),
                         casting_lights=bool(casting.any()),
                         shadowed_tubes=bool((casting & (scene.lights.kind == CYLINDER)).any()),
                         transparent_opaque=not draws_transparent,
                         light_paths=light_paths(scene),
                         light_names=tuple(scene.lights.paths), light_tags=tuple(scene.lights.groups),
                         dome_group=next((d.group for d in domes if d.group), "") if domes else None,
                         domes=bool(domes))
