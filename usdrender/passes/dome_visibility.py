"""The DomeLights' occlusion as a pass of its own: depth maps of the scene seen from a set of
directions over the sky (docs/lights.md, DomeLight "Occlusion"), published as a Resource the
shading passes read through their ``dome_visibility`` port. A pipeline need not list it: one is
added before the first shading pass whose ``dome_occlusion.enable`` is set (none for a pass with
it off), with that pass's ``dome_occlusion`` parameters. It offers nothing (and the shading
passes compile the lookups out) when occlusion is off or the scene has no emitting dome."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from usdrender.passes.base import Input, Output, PassParams, Reflection, RenderPass, Resource, SceneFeatures


def _dome_visibility(ctx, programs):
    from usdrender.gpu.dome_visibility import DomeVisibility  # GL, loaded when a graph is built

    return DomeVisibility(ctx, programs)


DOME_VISIBILITY = Resource("dome_visibility", _dome_visibility)


OcclusionResolution = Literal["full", "half", "quarter"]
RESOLUTION_SCALE = {"full": 1, "half": 2, "quarter": 4}


class DomeMapSettings(BaseModel):
    """The domes' visibility maps (a ``dome_visibility`` pass's keys, and those of lighting,
    forward and transparent's ``dome_occlusion`` but ``resolution``)."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)

    enable: bool = Field(False, description=(
        "occlude the domes' diffuse and specular light by the scene, seen from `directions` "
        "shadow-mapped directions over the sky"))
    directions: int = Field(32, ge=1, le=256, description=(
        "directions over the whole sphere: a quarter uniform, the rest importance-sampled "
        "from a textured dome's luminance (all uniform for an untextured dome)"))
    size: int | Literal["auto"] = Field("auto", description=(
        "texels per side of each direction's orthographic depth map (it covers what the "
        "camera sees of the scene), 32 to 4096; auto: a quarter of the image's longer side, "
        "64 to 256 (a 64-pixel render fills 64² maps, a 1080p one 256²)"))

    bounce: bool = Field(False, description=(
        "the domes' light bounced by what hides the sky: where a direction's map hides it, the "
        "occluder's diffuse radiance (its albedo times the domes' light it sees, with that "
        "bounced once by what it sees, over pi) takes the sky's place in the diffuse and in a "
        "sharp reflection (the first two bounces); the indirect light's surfels carry the "
        "domes' light from the third bounce on"))

    @field_validator("size")
    @classmethod
    def _size_in_range(cls, v):
        if v != "auto" and not 32 <= v <= 4096:
            raise ValueError(f"must be auto or 32 to 4096, got {v}")
        return v


class DomeOcclusionSettings(DomeMapSettings):
    """How the domes' light is occluded by the scene (the same keys under lighting, forward and
    transparent's ``dome_occlusion``)."""

    resolution: OcclusionResolution = Field("half", description=(
        "lighting only: where the visibility is resolved: in a dome_occlusion pass at half or "
        "quarter resolution, upsampled by depth and normal as the lighting pass reads it, or "
        "per pixel in the lighting pass (full); forward and transparent resolve it per pixel"))
    refine: bool = Field(True, description=(
        "lighting at half or quarter only: resolve the visibility coarser first, and look the "
        "maps up at `resolution` only where the coarse texels disagree (the dome_occlusion "
        "pass's `refine`)"))


def occludes(settings: DomeMapSettings, features: SceneFeatures | None) -> bool:
    """Whether maps can exist: None while validating (the pass declares its port: `usdrender
    passes` lists it, and ``--set ...enable=true`` may turn it on later), else occlusion on and a
    scene with an emitting dome."""
    return features is None or (settings.enable and features.domes)


class DomeVisibilityParams(DomeMapSettings, PassParams):
    pass


class DomeVisibilityPass(RenderPass):
    """Renders the scene's depth from a set of directions over the sky, importance-sampled from
    the domes' luminance, for the shading passes' dome occlusion; re-rendered only when the
    camera, the scene or the domes change."""

    type_name = "dome_visibility"
    Params = DomeVisibilityParams
    requires = ("dome",)

    def reflect(self, features=None) -> Reflection:
        if not occludes(self.params, features):
            return Reflection()
        return Reflection(
            inputs=[Input("dome", ("dome",), description="the DomeLights' maps (their luminance "
                          "and orientation)")],
            outputs=[Output("maps", DOME_VISIBILITY, description=(
                "the directions' depth maps and their records"))])

    def execute(self, context) -> None:
        maps = context.output("maps")
        context.changed = maps.prepare(context, context.input("dome"), self.params.directions,
                                       self.params.size, context.features.transparent_opaque,
                                       self.params.bounce)
        context.stats["dome_visibility"] = maps.stats


def resolved_scale(width: int, low_width: int) -> int:
    """The scale a texture ``low_width`` wide was resolved at for a frame ``width`` wide
    (TextureFormat rounds the size up)."""
    return next((s for s in RESOLUTION_SCALE.values() if -(-width // s) == low_width), 1)


def bind_resolved(prog, visibility, resolved, context) -> None:
    """What common/dome_resolved.glsl reads (DOME_OCCLUSION 2): the resolved visibility, its
    scale, the G-buffer and the camera's matrices for the upsample's weights, and the maps
    (a sharp lobe's reflection ray is marched per pixel); off while ``visibility`` (the maps)
    is disabled or empty."""
    from usdrender.gpu.conventions import gl_matrix  # GL: not loaded while validating

    camera = context.camera
    visibility.bind(prog)
    prog.set("u_dome_resolved_scale", resolved_scale(context.width, resolved.width))
    prog.textures(u_dome_resolved=resolved, u_depth=context.input("depth"),
                  u_normal_material=context.input("normal_material"))
    prog.uniforms(u_view=gl_matrix(camera.view), u_projection=gl_matrix(camera.projection))
