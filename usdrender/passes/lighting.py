"""Deferred lighting from the G-buffer, in one of four modes that give the same image and
differ only in which lights each pixel visits (docs/many-lights.md):

- ``fullscreen``: one full-screen pass looping over every light;
- ``volumes``: light volumes, one instanced sphere per light;
- ``tiled``: per-tile light lists bounded by each tile's depth range;
- ``clustered``: per-cluster lists, tiles times exponential depth slices.

Every mode shares its BRDF, light range and falloff with the forward pass."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import Field, field_validator

from usdrender.gpu.conventions import gl_matrix
from usdrender.gpu.shadow_settings import ShadowSettings
from usdrender.passes.base import (
    AovSpec,
    Input,
    Output,
    PassParams,
    Reflection,
    RenderPass,
    TextureFormat,
    shading_defines,
)
from usdrender.passes.common.aov_splits import FLOAT_HDR, AovSplits, split_aovs
from usdrender.passes.dome_visibility import DomeOcclusionSettings, bind_resolved
from usdrender.passes.gbuffer import bind_extended, extended_defines, gbuffer_inputs
from usdrender.scene.light_groups import path_label
from usdrender.scene.types import DEFAULT_CUTOFF

ShadingModel = Literal["preview_surface", "blinn_phong"]
SpecularLobe = Literal["spec", "storm"]
LightingMode = Literal["fullscreen", "volumes", "tiled", "clustered"]
LightGroupMode = Literal["attribute", "per_light"]
Quality = Literal["fast", "reference"]
HDR = TextureFormat(4, "f2")
DOME_BACKGROUND = Field(True, description=(
    "show the stage's DomeLights where no geometry covers a pixel (alpha stays 0)"))
LIGHT_GROUPS = Field("attribute", description=(
    "the lightgroup_NAME AOVs: groups named by each light's usdrender:lightGroup (else "
    "karma:light:lpetag), or one group per light, named after its path (docs/outputs.md)"))


class ShadingParams(PassParams):
    """Shared by the lighting, forward and transparent passes so all shade alike."""

    shading_model: ShadingModel = Field("preview_surface", description=(
        "UsdPreviewSurface as Hydra Storm shades it, or Blinn-Phong"))
    specular: SpecularLobe = Field("spec", description=(
        "UsdPreviewSurface's GGX lobe as its specification says (spec), or with Hydra Storm's "
        "epsilon 0.001 in D and in 4 n.l n.v (storm: brighter highlights, 1.6x at roughness "
        "0.2), for comparisons with Storm; the LTC table of area lights is fitted to each"))
    shininess: float = Field(32.0, gt=0.0, le=10000.0, description="blinn_phong exponent")
    specular_strength: float = Field(0.5, ge=0.0, le=100.0, description="blinn_phong weight")
    cutoff: float = Field(DEFAULT_CUTOFF, gt=0.0, le=1e6, description=(
        "irradiance (the units of E) where a light ends: its range is sqrt(max(I) / cutoff) "
        "past its shape (I: its peak intensity), with a smooth window to 0 at the end"))
    ambient: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), description="a uniform radiance, diffuse only, for experiments "
        "(ambient.glsl); the stage's DomeLights are image-based lighting (docs/lights.md)")

    quality: Quality = Field("fast", description=(
        "fast: small lights shaded by closed forms and shadow filters that skip work, each "
        "within its documented bound (docs/lights.md); reference: every area light "
        "integrated over its shape, full PCSS (for comparisons)"))
    shadows: ShadowSettings = Field(default_factory=ShadowSettings, description=(
        "shadow maps (the same keys under lighting, forward and transparent, and in a "
        "`shadows` pass): the parameters of the shadow-map pass added for this pass"))
    dome_occlusion: DomeOcclusionSettings = Field(default_factory=DomeOcclusionSettings, description=(
        "the DomeLights occluded by the scene (the same keys under lighting, forward and "
        "transparent, and in a `dome_visibility` pass): the parameters of the pass added for "
        "this one"))

    @field_validator("ambient")
    @classmethod
    def _non_negative(cls, v):
        if min(v) < 0.0:
            raise ValueError(f"each component must be >= 0, got {list(v)}")
        return v


class LightingParams(ShadingParams):
    mode: LightingMode = Field("tiled", description="which lights each pixel visits; same image")
    tile_size: int = Field(16, ge=4, le=128, description="tile side in pixels (tiled, clustered)")
    slices: int = Field(16, ge=2, le=128, description="exponential depth slices (clustered)")
    dome_background: bool = DOME_BACKGROUND
    light_groups: LightGroupMode = LIGHT_GROUPS


def light_inputs() -> list[Input]:
    """The ports of every pass that loops over the lights: shadow maps (unbound when no light
    casts), the domes' maps and their visibility maps (unbound when occlusion is off or the
    scene has no dome)."""
    return [Input("shadows", ("shadows",), optional=True,
                  description="shadow maps (a shadows pass, added when the pipeline has none)"),
            Input("dome", ("dome",), description="the DomeLights' maps (a dome pass, added when "
                  "the pipeline has none)"),
            Input("dome_visibility", ("dome_visibility",), optional=True, description=(
                "the domes' visibility maps (a dome_visibility pass, added when the pipeline "
                "has none)"))]


# the lighting pass's and SSR's: what a dome_occlusion pass resolved (unbound at resolution: full)
RESOLVED_INPUT = Input("dome_occlusion", ("dome_occlusion",), optional=True, description=(
    "the domes' visibility resolved at half or quarter resolution (a dome_occlusion pass, added "
    "when the pipeline has none); unbound, the maps are looked up per pixel"))


class ShadesLights(RenderPass):
    """Base of the passes that loop over the stage's lights: they read the shadow maps and the
    domes' maps, which the pipeline adds before the first of them."""

    requires = ("shadows", "dome", "dome_visibility")

    @classmethod
    def required_params(cls, type_name: str, params: ShadingParams) -> dict:
        if type_name == "shadows":
            return {**params.shadows.model_dump(), "cutoff": params.cutoff}
        if type_name == "dome_visibility":  # the maps: every key but where they are resolved
            return params.dome_occlusion.model_dump(exclude={"resolution"})
        if type_name == "dome_occlusion":
            return {"resolution": params.dome_occlusion.resolution}
        return {}

    @classmethod
    def reads_required(cls, type_name: str, params: ShadingParams) -> bool:
        return type_name != "dome_visibility" or params.dome_occlusion.enable


def apply_shading_uniforms(prog, params: ShadingParams, context) -> None:
    scene = context.scene
    prog.uniforms(u_light_count=scene.light_count, u_distant_count=scene.distant_count,
                  u_light_cutoff=params.cutoff, u_shininess=params.shininess,
                  u_specular_strength=params.specular_strength,
                  u_camera_position=tuple(float(c) for c in context.camera.position))
    # LTC tables, IES profiles and RectLight textures, for the programs with the light loop
    scene.light_textures.bind(prog, params.specular)
    if prog.includes("common/ambient.glsl"):
        # the ambient is a light too: the camera's exposure scales it like the others
        exposure = scene.scene.camera.exposure_scale
        prog.set("u_ambient", tuple(float(a) * exposure for a in params.ambient))
    shadows = context.input("shadows")
    if shadows is not None and prog.includes("common/shadows.glsl"):
        shadows.bind(prog)
    if prog.includes("common/ibl.glsl"):
        context.input("dome").bind(prog)
        prog.set("u_dome_background", bool(getattr(params, "dome_background", False)))
        bind_dome_visibility(prog, context)


def bind_dome_visibility(prog, context) -> None:
    """The domes' occlusion as dome_occlusion_defines compiled it: the resolved visibility
    where a dome_occlusion pass is wired, else the maps, else nothing."""
    visibility, resolved = context.input("dome_visibility"), context.input("dome_occlusion")
    if resolved is not None and visibility is not None:
        bind_resolved(prog, visibility, resolved, context)
    elif visibility is not None:
        visibility.bind(prog)


def dome_occlusion_defines(context) -> dict[str, object]:
    """DOME_OCCLUSION (common/dome_visibility.glsl): 2 where a dome_occlusion pass's resolved
    visibility is wired (the lighting pass, SSR), 1 where only the maps are (per-pixel
    lookups), 0 without either."""
    if context.input("dome_visibility") is None:
        return {"DOME_OCCLUSION": 0}
    return {"DOME_OCCLUSION": 2 if context.input("dome_occlusion") is not None else 1}


def asked_splits(params: LightingParams, features) -> AovSplits | None:
    """The lobe and light-group AOVs the render reads of a pass shading with ``params`` (the
    lighting's, or the forward pass's)."""
    return AovSplits.asked(features, params.light_groups == "per_light")


def shadow_defines(context) -> dict[str, object]:
    """SHADOWS (shaders/common/lights.glsl): 1 where shadow maps are wired, which they are only
    when the pass renders shadows and the scene has a light that casts; else the lookups are
    compiled out of the light loops. Decided per graph, from its scene features: a frame whose
    lights start or stop casting gets a new graph."""
    return {"SHADOWS": int(context.input("shadows") is not None)}


def quality_defines(params: ShadingParams) -> dict[str, object]:
    """QUALITY_REFERENCE 1 for ``quality: reference`` (lights.glsl, area_lights.glsl and
    shadows.glsl keep their exact paths); left undefined for ``fast``, whose shortcuts sit
    under ``#ifndef QUALITY_REFERENCE``."""
    return {"QUALITY_REFERENCE": 1} if params.quality == "reference" else {}


def specular_defines(params: ShadingParams) -> dict[str, object]:
    """SPECULAR_STORM 1 for ``specular: storm`` (common/constants.glsl); left undefined for
    ``spec``, the default, so its programs are those of a pipeline that does not say."""
    return {"SPECULAR_STORM": 1} if params.specular == "storm" else {}


def light_loop_defines(params: ShadingParams, context) -> dict[str, object]:
    """The defines of every program with the light loop: shading model, specular lobe,
    shadows, quality, and the code paths the scene's lights and materials take
    (usdrender.scene.features.light_paths)."""
    return {**shading_defines(params.shading_model), **specular_defines(params),
            **shadow_defines(context), **quality_defines(params),
            "LIGHT_PATHS": context.features.light_paths, **dome_occlusion_defines(context)}


def bind_gbuffer(prog, context) -> None:
    """The G-buffer textures and what common/deferred.glsl needs to rebuild positions."""
    prog.textures(u_depth=context.input("depth"), u_normal_material=context.input("normal_material"),
                  u_albedo_roughness=context.input("albedo_roughness"))
    prog.uniforms(u_inverse_view_projection=gl_matrix(np.linalg.inv(context.camera.view_projection)),
                  u_size=(float(context.width), float(context.height)))
    bind_extended(prog, context)


def bind_occlusion(prog, context) -> None:
    occlusion = context.input("occlusion")
    prog.set("u_use_occlusion", occlusion is not None)
    if occlusion is not None:
        prog.texture("u_occlusion", occlusion)


def shadow_channel(path: str) -> str:
    """The shadow AOV's channel for a light path: /Lights/Sun -> Lights_Sun (as the light
    groups of ``light_groups: per_light`` are named)."""
    return path_label(path)


def shadow_aov(params: ShadowSettings) -> AovSpec:
    return AovSpec("shadow", ("Y", *(shadow_channel(p) for p in params.aov_lights)), "data",
                   ssaa_filter="box", description=(
                       "lit fraction (1 lit, 0 in shadow) for the most important shadowed light "
                       "reaching each pixel, then one channel per light of shadows.aov_lights"))


@dataclass
class ShadingDraw:
    """One full-screen shading draw of the lighting pass: its program (``unrefined``: for
    frames whose tile lists are too short to refine), vertex array, light volumes, targets, and
    the light groups it writes (None: the split AOVs are not asked for)."""

    program: object
    vao: object
    unrefined: object
    volumes: object
    fbo: object
    batch: range | None


class LightingPass(ShadesLights):
    """Shades every G-buffer pixel once with the stage's lights (UsdPreviewSurface or
    Blinn-Phong), in fullscreen, light-volume, tiled or clustered mode; emission, distant
    lights and the DomeLights (image-based) once per pixel, the ambient occlusion input on
    the domes' light and the ambient term; the domes are the background of empty pixels."""

    type_name = "lighting"
    renders_scene = True
    Params = LightingParams
    # the domes' visibility resolved at a reduced resolution (forward and transparent, which
    # have no G-buffer to resolve it from, look the maps up per pixel)
    requires = (*ShadesLights.requires, "dome_occlusion")

    @classmethod
    def reads_required(cls, type_name: str, params: ShadingParams) -> bool:
        if type_name == "dome_occlusion":
            return params.dome_occlusion.enable and params.dome_occlusion.resolution != "full"
        return super().reads_required(type_name, params)

    def reflect(self, features=None) -> Reflection:
        internal = {"accumulated": TextureFormat(4, "f4")} if self.params.mode == "volumes" else {}
        splits = asked_splits(self.params, features)
        if splits is not None:
            internal.update(splits.internal())
            if self.params.mode == "volumes":  # the light volumes' sums of the same
                internal.update({f"accumulated_{name}": TextureFormat(4, "f4")
                                 for name in ("diffuse", *map(splits.texture, range(4)))})
        return Reflection(
            inputs=[*gbuffer_inputs(),
                    Input("occlusion", ("ssao",), optional=True,
                          description="ambient occlusion (an ssao pass) on the domes and the ambient"),
                    *light_inputs(), RESOLVED_INPUT],
            outputs=[Output("out", HDR if splits is None else FLOAT_HDR, primary=True,
                            alias="lighting", description="scene-linear HDR result")],
            internal=internal,
            aovs=[AovSpec("lighting", ("R", "G", "B", "A"), "colour", sources=("lighting",),
                          description="scene-linear result of the lighting pass, A = coverage"),
                  shadow_aov(self.params.shadows), *split_aovs(features, self.per_light)])

    @property
    def per_light(self) -> bool:
        return self.params.light_groups == "per_light"

    def setup(self, context) -> None:
        from usdrender.passes.common.light_grid import LightGrid

        mode = self.params.mode
        base: dict[str, object] = {**light_loop_defines(self.params, context), **extended_defines(context)}
        self.splits = asked_splits(self.params, context.features)
        self.group_buffer = None
        self.grid: LightGrid | None = None
        if mode in ("tiled", "clustered"):
            slices = self.params.slices if mode == "clustered" else 1
            # blinn_phong's specular lacks the n.l factor: a light behind a surface still adds
            self.grid = LightGrid(context, self.params.tile_size, slices,
                                  facing=self.params.shading_model != "blinn_phong")
        # one draw, or one per batch of light groups when the split AOVs are asked for
        batches = self.splits.batches if self.splits else [None]
        self.draws = [self._draw(context, base, batch) for batch in batches]
        self.program, self.volumes = self.draws[0].program, self.draws[0].volumes
        self.shadow_target = self.shadow_fbo = None  # the shadow AOV's, made when asked for

    def _draw(self, context, base: dict[str, object], batch: range | None) -> ShadingDraw:
        """The programs and targets of one shading draw (``batch``: its light groups)."""
        from usdrender.passes.common.light_volumes import LightVolumes

        self.defines = {**base, **(AovSplits.defines(batch) if batch is not None else {})}
        targets = [context.output("out"), *(self.splits.targets(context, batch) if batch is not None else [])]
        volumes = unrefined = None
        if self.params.mode == "fullscreen":
            program = context.program("fullscreen.vert", "lighting.frag", self.defines)
        elif self.params.mode == "volumes":
            sums = [context.texture("accumulated")]
            if batch is not None:
                sums += [context.texture(f"accumulated_{n}")
                         for n in ("diffuse", *map(AovSplits.texture, range(len(batch))))]
            volumes = LightVolumes(context, {**self.defines, "SPLIT_VOLUMES": int(batch is not None)}, *sums)
            program = self.lists_program(context, VOLUMES=1)
        else:
            # tiled mode reads the block lists; the tile lists when those would not fit, or
            # when tiles are not made of whole blocks
            program = self.lists_program(context, REFINED=int(self.grid.refine_program is not None))
            # the frames whose tile lists are too short to refine shade the tile lists: made
            # here, not at the first such frame, so that `usdrender warmup` compiles it
            unrefined = self.lists_program(context) if self.grid.refine_program else None
        return ShadingDraw(program, context.fullscreen_vao(program), unrefined, volumes,
                           context.framebuffer(targets), batch)

    def lists_program(self, context, **extra: object):
        """lighting_lists.frag for this mode's grid; ``extra`` defines select variants."""
        grid = self.grid.defines if self.grid else {"TILE_SIZE": 16, "SLICES": 1}
        defines = {**self.defines, **grid, "VOLUMES": 0, "COUNT_ONLY": 0, "FLOOR": 0, "REFINED": 0,
                   **extra}
        return context.program("fullscreen.vert", "lighting_lists.frag", defines)

    def execute(self, context) -> None:
        if self.splits is not None:
            self.group_buffer = self.splits.upload(context, self.group_buffer)
        if self.grid:
            self.grid.build(context, self.params.cutoff)
            context.stats["light_list_entries"] = self.grid.pairs
        for draw in self.draws:
            if draw.volumes:
                prog = draw.volumes.program
                bind_gbuffer(prog, context)
                apply_shading_uniforms(prog, self.params, context)
                self.bind_splits(prog, draw)
                prog.set("u_view_projection", gl_matrix(context.camera.view_projection))
                draw.volumes.draw(context)
            prog = draw.program
            if self.grid and self.grid.refine_program is not None and not self.grid.refined:
                prog = draw.unrefined
            self.shade(context, prog, draw=draw)

    def bind_splits(self, prog, draw: ShadingDraw) -> None:
        if draw.batch is not None:
            self.splits.bind(prog, draw.batch, self.group_buffer)

    def shade(self, context, prog, target=None, draw: ShadingDraw | None = None) -> None:
        """The full-screen shading draw of the current mode (into the output by default)."""
        draw = draw or self.draws[0]
        bind_gbuffer(prog, context)
        apply_shading_uniforms(prog, self.params, context)
        self.bind_splits(prog, draw)
        if draw.volumes:
            prog.texture("u_accumulated", draw.volumes.accumulated)
            if draw.batch is not None:
                sums = draw.volumes.sums
                prog.texture("u_accumulated_diffuse", sums[1])
                for k in range(4):  # the slots this draw does not write read any texture
                    prog.texture(f"u_accumulated_group{k}", sums[2 + k] if 2 + k < len(sums) else sums[0])
        if self.grid:
            self.grid.set_uniforms(prog, context)
            self.grid.bind()
        bind_occlusion(prog, context)
        (target or draw.fbo).use()
        context.ctx.enable_only(context.ctx.NOTHING)
        context.scene.bind_storage()
        if prog is draw.program:
            draw.vao.render(vertices=3)
        else:
            vao = context.ctx.vertex_array(prog.mgl, [])
            vao.render(vertices=3)
            vao.release()

    def read_aov(self, name: str, context) -> np.ndarray:
        if name == "shadow":
            return self.shadow_image(context)
        split = self.splits.read(name, context) if self.splits is not None else None
        return split if split is not None else context.read(context.output("out"))

    def shadow_image(self, context) -> np.ndarray:
        """The shadow AOV, drawn from the G-buffer and this frame's maps when asked for (every
        pixel lit where no light casts)."""
        shadows = context.input("shadows")
        if shadows is None:
            channels = 1 + len(self.params.shadows.aov_lights)
            return np.ones((context.height, context.width, channels), np.float32)
        # the same shadow filtering as the shading (quality_defines: shadows.glsl's shortcuts)
        program = context.program("fullscreen.vert", "shadow_aov.frag",
                                  {**extended_defines(context), **quality_defines(self.params)})
        if self.shadow_target is None:
            self.shadow_target = context.new_texture(context.size, 4, dtype="f4")
            self.shadow_fbo = context.framebuffer([self.shadow_target])
        target, fbo = self.shadow_target, self.shadow_fbo
        bind_gbuffer(program, context)
        scene = context.scene
        program.uniforms(u_light_count=scene.light_count, u_distant_count=scene.distant_count,
                         u_light_cutoff=self.params.cutoff)
        shadows.bind(program)
        paths = scene.scene.lights.paths
        planned = {paths[s.index]: k for k, s in enumerate(shadows.plan.lights)}
        records = [planned.get(p, -1) for p in self.params.shadows.aov_lights]
        program.set("u_shadow_count", len(shadows.plan.lights))
        program.set("u_aov_records", records + [-1] * (3 - len(records)))
        fbo.use()
        context.ctx.enable_only(context.ctx.NOTHING)
        context.scene.bind_storage()
        vao = context.ctx.vertex_array(program.mgl, [])
        vao.render(vertices=3)
        vao.release()
        return context.read(target, components=1 + len(records))

    def release(self) -> None:
        if self.grid is not None:
            self.grid.release()
