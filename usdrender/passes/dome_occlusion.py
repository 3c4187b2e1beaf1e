"""The DomeLights' visibility resolved in screen space (docs/lights.md, DomeLight "Occlusion"):
the diffuse and specular fractions of common/dome_visibility.glsl, looked up in the
dome_visibility pass's maps for one G-buffer pixel of each 2 x 2 (or 4 x 4) block, which the
lighting pass upsamples by depth and normal as it reads them (common/surface_upsample.glsl).
With ``refine`` (the default) the maps are looked up for every texel only at a coarser scale
(4 times, at 1080p eighth resolution), and at each finer one (2 times, then the output's) only
for the texels whose four coarser neighbours disagree, listed by the fragment pass and looked up
by a compute pass; the rest take their neighbours' mean. A pipeline need not list it: one is
added before a lighting pass whose ``dome_occlusion`` is on at ``resolution: half`` or
``quarter``. It offers nothing where the scene has no emitting dome, and then the lighting pass
compiles the lookups out."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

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
from usdrender.passes.dome_visibility import RESOLUTION_SCALE, bind_resolved
from usdrender.passes.gbuffer import extended_defines, gbuffer_inputs

BLUR_RADIUS = 1  # resolved texels each side
# refining: coarser passes before the last, at 4 and 2 times its scale (eighth and quarter
# resolution before half), and the spread of four coarse values a texel takes their mean over
REFINE_LEVELS = 2
REFINE_TOLERANCE = 0.1
REFINE_GROUP = 64  # local_size_x of shaders/dome_occlusion_refine.comp
# texels along the longer side a coarser pass needs at least: the mean of four coarse texels
# misses a contact shadow's curve once they span much of it (a 64-pixel render's eighth
# resolution lifted a sphere's contact ring from 0.77 to 0.84)
MIN_COARSE_TEXELS = 128
LAST = ("raw", "blurred_x", "surface")  # the last pass's textures; its blur writes ``out``


def level_textures(level: int) -> tuple[str, str, str, str]:
    """A coarser pass's resolved, half-blurred and surface textures, and the blurred one the
    next pass reads (level 1: the next-to-last pass)."""
    return f"raw_{level}", f"blurred_x_{level}", f"surface_{level}", f"blurred_{level}"


class DomeOcclusionParams(PassParams):
    resolution: Literal["half", "quarter"] = Field("half", description=(
        "the G-buffer pixels resolved: one of each 2 x 2 (half) or 4 x 4 block (quarter)"))
    refine: bool = Field(True, description=(
        "resolve every texel at 4 times that scale first, then at 2 times and at `resolution` "
        "only where the four coarser texels around one differ from its surface or from each "
        "other (silhouettes, creases, contact shadows' edges, a mirror's horizon); elsewhere "
        "they take those texels' mean. A coarser pass keeps at least 128 texels along the "
        "frame's longer side (one below 1024 pixels, none below 512)"))


class DomeOcclusionPass(RenderPass):
    """The domes' diffuse and specular visibility at half or quarter resolution, from the
    visibility maps, for the lighting pass to upsample by depth and normal."""

    type_name = "dome_occlusion"
    Params = DomeOcclusionParams
    requires = ("dome_visibility",)

    @classmethod
    def required_params(cls, type_name: str, params: PassParams) -> dict:
        return {"enable": True}  # listed alone, it asks for the default maps

    @property
    def scale(self) -> int:
        return RESOLUTION_SCALE[self.params.resolution]

    def reflect(self, features=None) -> Reflection:
        if features is not None and not features.domes:
            return Reflection()
        low = TextureFormat(4, "f2", scale=self.scale)
        return Reflection(
            inputs=[*gbuffer_inputs(),
                    Input("dome_visibility", ("dome_visibility",), description=(
                        "the domes' visibility maps (a dome_visibility pass, added when the "
                        "pipeline has none)"))],
            # 16-bit: 8 would band a slow gradient under a bright sky
            outputs=[Output("out", low, description="(diffuse R, G, B, specular) visibility "
                            "of the domes at 1/scale resolution, 1 = open")],
            # the resolved visibility, the blur's first half, each texel's view normal and z
            internal={"raw": low, "blurred_x": low, "surface": TextureFormat(4, "f4", scale=self.scale),
                      **self._coarse_textures()},
            aovs=[AovSpec("dome_occlusion", ("diffuse.R", "diffuse.G", "diffuse.B", "specular"),
                          "data", ssaa_filter="box",
                          description="the domes' visible fraction of the irradiance (per "
                          "channel, with `bounce` plus what the occluders reflect in its place, "
                          "relative to it) and of the reflection (a sharp lobe's from its ray), as "
                          "the lighting pass takes them, 1 = open")])

    @property
    def levels(self) -> int:
        """The coarser passes the textures are declared for (setup may use fewer)."""
        return REFINE_LEVELS if self.params.refine else 0

    def levels_for(self, width: int, height: int) -> int:
        """The coarser passes a frame of this size gets: those at least MIN_COARSE_TEXELS
        texels along its longer side."""
        longer = max(width, height)
        return next((k for k in range(self.levels, 0, -1)
                     if -(-longer // (self.scale << k)) >= MIN_COARSE_TEXELS), 0)

    def _coarse_textures(self) -> dict[str, TextureFormat]:
        """Each coarser pass's textures (level_textures), at 2**level times the scale."""
        textures = {}
        for level in range(1, self.levels + 1):
            low = TextureFormat(4, "f2", scale=self.scale << level)
            raw, blurred_x, surface, blurred = level_textures(level)
            textures.update({raw: low, blurred_x: low, blurred: low,
                             surface: TextureFormat(4, "f4", scale=self.scale << level)})
        return textures

    def setup(self, context) -> None:
        surface_defines = {**shading_defines("preview_surface"), **extended_defines(context)}
        # the sharp lobes' reflection ray is the lighting pass's, per pixel: resolved here, a
        # mirror's reflection would turn within a block
        defines = {**surface_defines, "DOME_OCCLUSION": 1, "DOME_SHARP_RAY": 0}
        plain = context.program("fullscreen.vert", "dome_occlusion.frag", defines)
        levels = self.levels_for(context.width, context.height)
        refine = context.program("fullscreen.vert", "dome_occlusion.frag", {**defines, "DOME_REFINE": 1}) \
            if levels else plain
        blur = context.program("fullscreen.vert", "ssao_blur.frag")
        # coarsest first: (scale, resolve, blur along x, along y, the textures of the blur)
        self.passes = []
        for level in range(levels, -1, -1):
            raw, blurred_x, surface, blurred = level_textures(level) if level else (*LAST, None)
            target = context.texture(blurred) if level else context.output("out")
            self.passes.append((self.scale << level,
                                context.fullscreen(plain if level == levels else refine,
                                                   context.texture(raw), context.texture(surface)),
                                context.fullscreen(blur, context.texture(blurred_x)),
                                context.fullscreen(blur, target), (raw, blurred_x, surface)))
        self.upsample = context.program("fullscreen.vert", "dome_occlusion_aov.frag",
                                        {**surface_defines, "DOME_OCCLUSION": 2})
        self.lookups = self.texel_list = None
        if levels:
            # the refined passes' leftover texels: a count, then one (x, y) word each
            raw = context.texture(LAST[0])
            self.texel_list = context.own(context.ctx.buffer(reserve=4 * (1 + raw.width * raw.height)))
            self.lookups = context.compute("dome_occlusion_refine.comp", defines)

    def _bind(self, prog, context, scale: int) -> None:
        """What a resolve (fragment or compute) reads: the G-buffer, the maps, the camera."""
        from usdrender.gpu.conventions import gl_matrix  # GL: not loaded while validating
        from usdrender.passes.lighting import bind_gbuffer

        bind_gbuffer(prog, context)
        context.input("dome_visibility").bind(prog)
        prog.set("u_scale", scale)
        prog.set("u_camera_position", tuple(float(c) for c in context.camera.position))
        prog.set("u_view", gl_matrix(context.camera.view))

    def _look_up_listed(self, context, scale: int, target) -> None:
        """The texels the refining pass listed, looked up into ``target`` by the compute pass."""
        ctx = context.ctx
        ctx.memory_barrier()
        count = int(np.frombuffer(self.texel_list.read(4), np.uint32)[0])
        if count == 0:
            return
        self._bind(self.lookups, context, scale)
        self.lookups.image("u_resolved", target, read=False, write=True)
        self.lookups.buffer("DomeRefine", self.texel_list)
        self.lookups.run(-(-count // REFINE_GROUP))
        ctx.memory_barrier()

    def execute(self, context) -> None:
        from usdrender.passes.common.screen import separable_blur

        context.scene.bind_storage()
        coarser = None  # the last pass's blurred visibility and its surface
        for scale, resolve, blur_x, blur_y, textures in self.passes:
            prog = resolve.program
            self._bind(prog, context, scale)
            if coarser is not None:
                prog.set("u_refine_tolerance", REFINE_TOLERANCE)
                prog.textures(u_coarse=coarser[0], u_coarse_surface=coarser[1])
                self.texel_list.write(np.zeros(1, np.uint32).tobytes())
                prog.buffer("DomeRefine", self.texel_list)
            resolve.draw()
            if coarser is not None:
                self._look_up_listed(context, scale, context.texture(textures[0]))
            # the jittered taps' noise, blurred by depth and normal as the AO is
            separable_blur(context, blur_x, blur_y, BLUR_RADIUS, textures)
            coarser = (blur_y.target, context.texture(textures[2]))

    def read_aov(self, name: str, context) -> np.ndarray:
        """The visibility at full resolution as the lighting pass takes it: upsampled, with a
        sharp lobe's reflection ray per pixel (1 where nothing was drawn)."""
        from usdrender.gpu.draw import FullScreen
        from usdrender.gpu.textures import read_texture
        from usdrender.passes.lighting import bind_gbuffer

        full = context.ctx.texture(context.size, 4, dtype="f4")
        draw = FullScreen(context.ctx, self.upsample, full)
        context.scene.bind_storage()
        bind_gbuffer(self.upsample, context)
        bind_resolved(self.upsample, context.input("dome_visibility"), context.output("out"), context)
        self.upsample.set("u_camera_position", tuple(float(c) for c in context.camera.position))
        draw.draw()
        pixels = read_texture(full, components=4)
        draw.release()
        full.release()
        return pixels
