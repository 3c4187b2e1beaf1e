"""Deferred lighting from the G-buffer, in one of four modes that give the same image and
differ only in which lights each pixel visits (docs/many-lights.md):

- ``fullscreen``: one full-screen pass looping over every light;
- ``volumes``: light volumes, one instanced sphere per light;
- ``tiled``: per-tile light lists bounded by each tile's depth range;
- ``clustered``: per-cluster lists, tiles times exponential depth slices.

Every mode shares its BRDF, light range and falloff with the forward pass."""

from __future__ import annotations

from dataclasses import dataclass, field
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
from usdrender.passes.common.shadow_defines import shadow_defines
from usdrender.passes.dome_visibility import DomeOcclusionSettings, bind_resolved
from usdrender.passes.gbuffer import bind_extended, extended_defines, gbuffer_inputs
from usdrender.passes.indirect_maps import IndirectSettings, offers_indirect
from usdrender.passes.lighting_rate import RATE_TEXTURES, HalfRate
from usdrender.scene.light_groups import path_label
from usdrender.scene.types import DEFAULT_CUTOFF

ShadingModel = Literal["preview_surface", "blinn_phong"]
SpecularLobe = Literal["spec", "storm"]
LightingMode = Literal["fullscreen", "volumes", "tiled", "clustered"]
LightGroupMode = Literal["attribute", "per_light"]
Quality = Literal["fast", "reference"]
ShadowMaskMode = Literal["quarter", "half", "full", "none"]
ShadingRate = Literal["half", "full"]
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
        "fast: small lights shaded by closed forms, within their documented bound "
        "(docs/lights.md); reference: every area light integrated over its shape (for "
        "comparisons); shadows are filtered alike in both"))
    shadows: ShadowSettings = Field(default_factory=ShadowSettings, description=(
        "shadow maps (the same keys under lighting, forward and transparent, and in a "
        "`shadows` pass): the parameters of the shadow-map pass added for this pass"))
    dome_occlusion: DomeOcclusionSettings = Field(default_factory=DomeOcclusionSettings, description=(
        "the DomeLights occluded by the scene (the same keys under lighting, forward and "
        "transparent, and in a `dome_visibility` pass): the parameters of the pass added for "
        "this one"))
    indirect: IndirectSettings = Field(default_factory=IndirectSettings, description=(
        "one bounce of indirect diffuse light from the shadowed lights (the same keys under "
        "lighting, forward and transparent, and in an `indirect_maps` pass): the parameters of "
        "the pass added for this one"))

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
    shadow_mask: ShadowMaskMode = Field("quarter", description=(
        "quality fast: each shadowed light's shadow filtered once per pixel into a "
        "screen-space mask (a shadow_mask pass) before the light loop, at quarter or half "
        "resolution upsampled where surface and shadow are smooth, or full; none: filtered "
        "in the loop (as quality reference)"))
    shading_rate: ShadingRate = Field("half", description=(
        "quality fast: the light loop shaded at every other pixel in x and y and brought to "
        "full resolution where the surface, its shading inputs and the light are smooth (within "
        "1/128 of the pixel's value), the full loop elsewhere; full: at every pixel, as quality "
        "reference, the volumes mode and the lobe and light-group AOVs always are"))


def half_rate(params: LightingParams, features) -> bool:
    """Whether the lighting pass shades its light loop at half rate: ``shading_rate: half``
    with quality fast, in a mode that loops per pixel (not volumes), no split AOVs asked for
    (they are summed per pixel)."""
    return (params.shading_rate == "half" and params.quality == "fast" and params.mode != "volumes"
            and asked_splits(params, features) is None)


def uses_shadow_mask(params: ShadingParams) -> bool:
    """Whether a pass with ``params`` reads a shadow mask: the lighting pass's, quality fast,
    with maps."""
    mode = getattr(params, "shadow_mask", "none")
    return mode != "none" and params.quality == "fast" and params.shadows.casts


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
                "has none)")),
            Input("indirect_maps", ("indirect_maps",), optional=True, description=(
                "the virtual point lights of the indirect light (an indirect_maps pass, added "
                "when the pipeline has none)"))]


# the domes' base-lobe reflection the lighting pass added (common/ibl.glsl's dome_specular),
# which SSR's composite replaces where its ray hits
DOME_SPECULAR = "dome_specular"
DOME_SPECULAR_FORMAT = TextureFormat(4, "f2")  # an image2D's rgba16f: no RGB image format


def dome_specular_output(features) -> list[Output]:
    """The lighting pass's dome reflection, offered for scenes with a dome (and while
    validating) and allocated only where a pass reads it (SSR), so it is written only then."""
    if features is not None and not features.domes:
        return []
    return [Output(DOME_SPECULAR, DOME_SPECULAR_FORMAT, alias=DOME_SPECULAR, on_demand=True, description=(
        "the domes' base-lobe reflection that out holds (occluded as there, without the AO's "
        "specular occlusion), where a surface is shaded; allocated and written only where a "
        "pass reads it (ssr, which replaces it where a ray hits)"))]


# the lighting pass's and SSR's: what a dome_occlusion pass resolved (unbound at resolution: full)
RESOLVED_INPUT = Input("dome_occlusion", ("dome_occlusion",), optional=True, description=(
    "the domes' visibility resolved at half or quarter resolution (a dome_occlusion pass, added "
    "when the pipeline has none); unbound, the maps are looked up per pixel"))


class ShadesLights(RenderPass):
    """Base of the passes that loop over the stage's lights: they read the shadow maps and the
    domes' maps, which the pipeline adds before the first of them."""

    requires = ("shadows", "dome", "dome_visibility", "indirect_maps")
    required_keys = {"shadows": "shadows", "dome_visibility": "dome_occlusion", "indirect_maps": "indirect"}

    @classmethod
    def required_params(cls, type_name: str, params: ShadingParams) -> dict:
        if type_name == "shadows":
            return {**params.shadows.model_dump(), "cutoff": params.cutoff}
        if type_name == "dome_visibility":  # the maps: every key but where they are resolved
            return params.dome_occlusion.model_dump(exclude={"resolution", "refine"})
        if type_name == "dome_occlusion":
            return params.dome_occlusion.model_dump(include={"resolution", "refine"})
        if type_name == "indirect_maps":
            return params.indirect.model_dump()
        if type_name == "shadow_mask":
            return {"cutoff": params.cutoff, "resolution": params.shadow_mask}
        return {}

    @classmethod
    def reads_required(cls, type_name: str, params: ShadingParams) -> bool:
        if type_name == "indirect_maps":
            return params.indirect.enable
        if type_name == "shadow_mask":
            return uses_shadow_mask(params)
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
    vpls = context.input("indirect_maps")
    if vpls is not None and prog.includes("common/indirect.glsl"):
        vpls.bind(prog)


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


def indirect_internal(settings: IndirectSettings, features) -> dict[str, TextureFormat]:
    """The gathered irradiance at 1/scale of the frame, where the pass may read indirect light."""
    if not offers_indirect(settings, features):
        return {}
    # the irradiance about the normal, and the mean radiance about the specular lobe's direction
    # (indirect_gather.frag)
    return {name: TextureFormat(4, "f2", scale=settings.scale) for name in ("indirect", "indirect_specular")}


INDIRECT_AOV = AovSpec("indirect", ("R", "G", "B"), "colour", description=(
    "indirect light (indirect.bounces of it), reflected by the diffuse lobe and by specular lobes rougher "
    "than 0.3, 0 with indirect.enable false (part of lighting; "
    "with diffuse, specular and emission it sums to lighting)"))


def asked_splits(params: LightingParams, features) -> AovSplits | None:
    """The lobe and light-group AOVs the render reads of a pass shading with ``params`` (the
    lighting's, or the forward pass's)."""
    return AovSplits.asked(features, params.light_groups == "per_light")


def shadow_mask_defines(context) -> dict[str, object]:
    """SHADOW_MASK (shaders/common/shadow_mask.glsl): 1 where the lighting pass reads the
    shadow mask (quality fast, maps wired), so its light loop reads a texel per shadowed light
    instead of filtering the maps."""
    return {"SHADOW_MASK": int(context.input("shadow_mask") is not None
                               and context.input("shadows") is not None)}


def bind_shadow_mask(prog, context) -> None:
    mask = context.input("shadow_mask")
    if mask is not None and prog.includes("common/shadow_mask.glsl"):
        mask.bind(prog)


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
            "LIGHT_PATHS": context.features.light_paths, **dome_occlusion_defines(context),
            # common/indirect.glsl: the gather only where the virtual point lights are wired
            "INDIRECT": int(context.input("indirect_maps") is not None)}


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
    """One full-screen shading draw of the lighting pass: its program, vertex array, light
    volumes, targets, the light groups it writes (None: the split AOVs are not asked for), its
    defines, and whether a frame may shade its tile lists unrefined (``unrefined``: those
    variants, compiled at the first such frame: most renders have none)."""

    program: object
    vao: object
    refines: bool
    volumes: object
    fbo: object
    batch: range | None
    defines: dict[str, object]
    rate: HalfRate | None = None  # the light loop at half rate (lighting_rate.py)
    unrefined: dict[tuple, object] = field(default_factory=dict)


class LightingPass(ShadesLights):
    """Shades every G-buffer pixel once with the stage's lights (UsdPreviewSurface or
    Blinn-Phong), in fullscreen, light-volume, tiled or clustered mode; emission, distant
    lights and the DomeLights (image-based) once per pixel, the ambient occlusion input on
    the domes' light and the ambient term; the domes are the background of empty pixels."""

    type_name = "lighting"
    renders_scene = True
    Params = LightingParams
    # the shadow mask after the maps (quality fast: reads_required), and the domes' visibility
    # resolved at a reduced resolution (forward and transparent, which have no G-buffer to
    # resolve it from, look the maps up per pixel), before this pass
    requires = ("shadows", "shadow_mask", "dome", "dome_visibility", "dome_occlusion", "indirect_maps")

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
                    *light_inputs(), *self.mask_input(), RESOLVED_INPUT],
            outputs=[Output("out", HDR if splits is None else FLOAT_HDR, primary=True,
                            alias="lighting", description="scene-linear HDR result"),
                     *dome_specular_output(features)],
            internal={**internal, **indirect_internal(self.params.indirect, features),
                      **(RATE_TEXTURES if half_rate(self.params, features) else {})},
            aovs=[AovSpec("lighting", ("R", "G", "B", "A"), "colour", sources=("lighting",),
                          description="scene-linear result of the lighting pass, A = coverage"),
                  shadow_aov(self.params.shadows), *split_aovs(features, self.per_light),
                  INDIRECT_AOV])

    def mask_input(self) -> list[Input]:
        """The shadow mask's port, for ``quality: fast`` only: the reference filters the maps
        in its light loop."""
        if not uses_shadow_mask(self.params):
            return []
        return [Input("shadow_mask", ("shadow_mask",), optional=True, description=(
            "each shadowed light's lit fraction per pixel (a shadow_mask pass, added when the "
            "pipeline has none)"))]

    @property
    def per_light(self) -> bool:
        return self.params.light_groups == "per_light"

    def setup(self, context) -> None:
        from usdrender.passes.common.light_grid import LightGrid

        mode = self.params.mode
        base: dict[str, object] = {**light_loop_defines(self.params, context), **extended_defines(context)}
        if uses_shadow_mask(self.params):
            base.update(shadow_mask_defines(context))
        self.splits = asked_splits(self.params, context.features)
        # the programs that call dome_light per pixel also write its reflection where SSR reads
        # it (the light loop's parts, the volumes' and the samples' draws do not: no define)
        self.dome_specular = context.output(DOME_SPECULAR)  # None: no dome, or nothing reads it
        self.out_defines = {"DOME_SPECULAR_OUT": 1} if self.dome_specular is not None else {}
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
        if half_rate(self.params, context.features):  # one draw: no split AOVs
            self.draws[0].rate = self._half_rate(context, self.draws[0])
        self.program, self.volumes = self.draws[0].program, self.draws[0].volumes
        self.aov_targets: dict[str, tuple] = {}  # the shadow and indirect AOVs', made when asked for
        self.gather = None
        if base["INDIRECT"]:
            program = context.program("fullscreen.vert", "indirect_gather.frag",
                                      {**base, **extended_defines(context)})
            self.gather = context.fullscreen(program, context.texture("indirect"),
                                             context.texture("indirect_specular"))

    def _draw(self, context, base: dict[str, object], batch: range | None) -> ShadingDraw:
        """The programs and targets of one shading draw (``batch``: its light groups)."""
        from usdrender.passes.common.light_volumes import LightVolumes

        self.defines = {**base, **(AovSplits.defines(batch) if batch is not None else {})}
        targets = [context.output("out"), *(self.splits.targets(context, batch) if batch is not None else [])]
        volumes = None
        if self.params.mode == "fullscreen":
            program = context.program("fullscreen.vert", "lighting.frag",
                                      {**self.defines, **self.out_defines})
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
        refines = bool(self.grid and self.grid.refine_program is not None)
        return ShadingDraw(program, context.fullscreen_vao(program), refines, volumes,
                           context.framebuffer(targets), batch, self.defines)

    def unrefined(self, context, draw: ShadingDraw, **extra: object):
        """The tile-list variant of ``draw``'s program (``extra``: LIGHT_PARTS), for the frames
        whose tile lists are too short to refine: compiled at the first such frame."""
        key = tuple(sorted(extra.items()))
        if key not in draw.unrefined:
            draw.unrefined[key] = self.lists_program(context, base=draw.defines, **extra)
        return draw.unrefined[key]

    def _half_rate(self, context, draw: ShadingDraw) -> HalfRate:
        """The half-rate programs of the mode's draw, on its own defines: its program and its
        tile-list variant with LIGHT_PARTS, and the upsample's."""
        if self.params.mode == "fullscreen":
            parts = context.program("fullscreen.vert", "lighting.frag", {**draw.defines, "LIGHT_PARTS": 1})
        else:
            parts = self.lists_program(context, base=draw.defines, LIGHT_PARTS=1,
                                       REFINED=int(draw.refines))
        return HalfRate.make(context, draw.defines, parts, self.out_defines)

    def lists_program(self, context, base: dict[str, object] | None = None, **extra: object):
        """lighting_lists.frag for this mode's grid on ``base`` (the pass's defines by default);
        ``extra`` defines select variants."""
        grid = self.grid.defines if self.grid else {"TILE_SIZE": 16, "SLICES": 1}
        shades_dome = not any(extra.get(k) for k in ("LIGHT_PARTS", "COUNT_ONLY", "FLOOR"))
        defines = {**(self.defines if base is None else base), **grid, "VOLUMES": 0, "COUNT_ONLY": 0,
                   "FLOOR": 0, "REFINED": 0, **extra, **(self.out_defines if shades_dome else {})}
        return context.program("fullscreen.vert", "lighting_lists.frag", defines)

    def execute(self, context) -> None:
        if self.splits is not None:
            self.group_buffer = self.splits.upload(context, self.group_buffer)
        if self.grid:
            self.grid.build(context, self.params.cutoff)
            context.stats["light_list_entries"] = self.grid.pairs
        self.gather_indirect(context)
        for draw in self.draws:
            if draw.volumes:
                prog = draw.volumes.program
                self.bind_shading(context, prog, draw)
                prog.set("u_view_projection", gl_matrix(context.camera.view_projection))
                draw.volumes.draw(context)
            unrefined = draw.refines and not self.grid.refined
            prog = self.unrefined(context, draw) if unrefined else draw.program
            if draw.rate is not None:
                self.shade_half_rate(context, draw, unrefined)
            self.shade(context, prog, draw=draw, depth_test=draw.rate is not None)
        context.ctx.enable_only(context.ctx.NOTHING)
        if self.dome_specular is not None:  # image stores, before SSR's composite fetches them
            context.ctx.memory_barrier()

    def shade_half_rate(self, context, draw: ShadingDraw, unrefined: bool) -> None:
        """The light loop's parts at half rate, where their estimate holds, then the estimate at
        full resolution there (marking those pixels in the depth the last, full draw tests)."""
        rate = draw.rate
        self.shade(context, self.unrefined(context, draw, LIGHT_PARTS=1) if unrefined else rate.parts,
                   target=rate.parts_fbo,
                   draw=draw)

        def bind(program) -> None:
            bind_gbuffer(program, context)
            if program.includes("common/lights.glsl"):
                apply_shading_uniforms(program, self.params, context)
                program.set("u_area_lights", False)  # they shade no light: no lobe to look up
            else:  # the samples' tests: their view distance
                program.set("u_camera_position", tuple(float(c) for c in context.camera.position))

        rate.draw_smoothness(context, bind)

        def bind_estimate(program) -> None:
            bind(program)
            bind_occlusion(program, context)
            self.bind_indirect(program, context)
            self.bind_dome_specular(program)

        rate.draw_estimate(context, bind_estimate)

    def gather_indirect(self, context) -> bool:
        """The indirect irradiance at 1/scale of the frame from the virtual point lights (none
        to gather: the shading skips the term by a uniform); True when it drew."""
        vpls = context.input("indirect_maps")
        if self.gather is None or not (vpls.enabled and vpls.count):
            return False
        prog = self.gather.program
        bind_gbuffer(prog, context)
        vpls.bind(prog)
        prog.set("u_indirect_scale", self.params.indirect.scale)
        prog.set("u_camera_position", tuple(float(c) for c in context.camera.position))
        context.scene.bind_storage()
        self.gather.draw()
        return True

    def bind_shading(self, context, prog, draw: ShadingDraw) -> None:
        """What the light volumes' draw and the full-screen draw both read: the G-buffer, the
        shading uniforms, the shadow mask and the draw's light groups."""
        bind_gbuffer(prog, context)
        apply_shading_uniforms(prog, self.params, context)
        bind_shadow_mask(prog, context)
        self.bind_dome_specular(prog)
        if draw.batch is not None:
            self.splits.bind(prog, draw.batch, self.group_buffer)

    def shade(self, context, prog, target=None, draw: ShadingDraw | None = None,
              depth_test: bool = False) -> None:
        """The full-screen shading draw of the current mode (into the output by default;
        ``depth_test``: only where the half-rate estimate left the depth cleared)."""
        draw = draw or self.draws[0]
        self.bind_shading(context, prog, draw)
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
        self.bind_indirect(prog, context)
        if depth_test:
            draw.rate.begin_rest(context)
        else:
            (target or draw.fbo).use()
            context.ctx.enable_only(context.ctx.NOTHING)
        context.scene.bind_storage()
        if prog is draw.program:
            draw.vao.render(vertices=3)
        else:
            vao = context.ctx.vertex_array(prog.mgl, [])
            vao.render(vertices=3)
            vao.release()

    def bind_dome_specular(self, prog) -> None:
        """The image the programs with DOME_SPECULAR_OUT write the domes' reflection to."""
        if self.dome_specular is not None and "u_dome_specular_out" in prog:
            prog.image("u_dome_specular_out", self.dome_specular, read=False)

    def bind_indirect(self, prog, context) -> None:
        """The gathered irradiance, for programs including common/indirect_deferred.glsl."""
        if self.gather is not None and prog.includes("common/indirect_deferred.glsl"):
            prog.textures(u_indirect=context.texture("indirect"),
                          u_indirect_specular=context.texture("indirect_specular"))
            prog.uniforms(u_indirect_scale=self.params.indirect.scale,
                          u_projection=gl_matrix(context.camera.projection))

    def read_aov(self, name: str, context) -> np.ndarray:
        if name == "shadow":
            return self.shadow_image(context)
        if name == "indirect":
            return self.indirect_image(context)
        split = self.splits.read(name, context) if self.splits is not None else None
        return split if split is not None else context.read(context.output("out"))

    def indirect_image(self, context) -> np.ndarray:
        """The indirect AOV: the term the shading added, drawn again alone (0 where nothing
        bounces light: no light casts)."""
        if self.gather is None:
            return np.zeros((context.height, context.width, 3), np.float32)
        program = context.program("fullscreen.vert", "indirect_aov.frag",
                                  {**light_loop_defines(self.params, context), **extended_defines(context)})
        bind_gbuffer(program, context)
        apply_shading_uniforms(program, self.params, context)
        self.bind_indirect(program, context)
        return self.draw_aov(context, program, "indirect", 3)

    def shadow_image(self, context) -> np.ndarray:
        """The shadow AOV, drawn from the G-buffer and this frame's maps when asked for (every
        pixel lit where no light casts)."""
        shadows = context.input("shadows")
        if shadows is None:
            channels = 1 + len(self.params.shadows.aov_lights)
            return np.ones((context.height, context.width, channels), np.float32)
        # the same shadow filtering as the shading's
        program = context.program("fullscreen.vert", "shadow_aov.frag",
                                  {**extended_defines(context), **quality_defines(self.params),
                                   **shadow_defines(context)})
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
        return self.draw_aov(context, program, "shadow", 1 + len(records))

    def draw_aov(self, context, program, name: str, components: int) -> np.ndarray:
        """One full-screen draw of ``program`` into the AOV ``name``'s float target (made at
        its first read) and its pixels."""
        if name not in self.aov_targets:
            target = context.new_texture(context.size, 4, dtype="f4")
            self.aov_targets[name] = (target, context.framebuffer([target]))
        target, fbo = self.aov_targets[name]
        fbo.use()
        context.ctx.enable_only(context.ctx.NOTHING)
        context.scene.bind_storage()
        vao = context.ctx.vertex_array(program.mgl, [])
        vao.render(vertices=3)
        vao.release()
        return context.read(target, components=components)

    def release(self) -> None:
        if self.grid is not None:
            self.grid.release()
