"""The DomeLights' visibility resolved in screen space (docs/lights.md, DomeLight "Occlusion"):
the diffuse and specular fractions of common/dome_visibility.glsl, looked up in the
dome_visibility pass's maps for one G-buffer pixel of each 2 x 2 (or 4 x 4) block, which the
lighting pass upsamples by depth and normal as it reads them (common/surface_upsample.glsl).
A pipeline need not list it: one is added before a lighting pass whose ``dome_occlusion`` is
on at ``resolution: half`` or ``quarter``. It offers nothing where the scene has no emitting
dome, and then the lighting pass compiles the lookups out."""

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


class DomeOcclusionParams(PassParams):
    resolution: Literal["half", "quarter"] = Field("half", description=(
        "the G-buffer pixels resolved: one of each 2 x 2 (half) or 4 x 4 block (quarter)"))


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
            internal={"raw": low, "blurred_x": low, "surface": TextureFormat(4, "f4", scale=self.scale)},
            aovs=[AovSpec("dome_occlusion", ("diffuse.R", "diffuse.G", "diffuse.B", "specular"),
                          "data", ssaa_filter="box",
                          description="the domes' visible fraction of the irradiance (per "
                          "channel) and of the reflection, upsampled as the lighting pass "
                          "reads it, 1 = open")])

    def setup(self, context) -> None:
        defines = {**shading_defines("preview_surface"), **extended_defines(context),
                   "DOME_OCCLUSION": 1}
        self.resolve = context.fullscreen(
            context.program("fullscreen.vert", "dome_occlusion.frag", defines), context.texture("raw"),
            context.texture("surface"))
        blur = context.program("fullscreen.vert", "ssao_blur.frag")
        self.blur_x = context.fullscreen(blur, context.texture("blurred_x"))
        self.blur_y = context.fullscreen(blur, context.output("out"))
        self.upsample = context.program("fullscreen.vert", "dome_occlusion_aov.frag",
                                        {"DOME_OCCLUSION": 2})

    def execute(self, context) -> None:
        from usdrender.gpu.conventions import gl_matrix  # GL: not loaded while validating
        from usdrender.passes.common.screen import separable_blur
        from usdrender.passes.lighting import bind_gbuffer

        prog, maps = self.resolve.program, context.input("dome_visibility")
        bind_gbuffer(prog, context)
        maps.bind(prog)
        prog.set("u_scale", self.scale)
        prog.set("u_camera_position", tuple(float(c) for c in context.camera.position))
        prog.set("u_view", gl_matrix(context.camera.view))
        context.scene.bind_storage()
        self.resolve.draw()
        # the jittered taps' noise, blurred by depth and normal as the AO is
        separable_blur(context, self.blur_x, self.blur_y, BLUR_RADIUS)

    def read_aov(self, name: str, context) -> np.ndarray:
        """The visibility at full resolution, upsampled as the lighting pass reads it (1 where
        nothing was drawn)."""
        from usdrender.gpu.draw import FullScreen
        from usdrender.gpu.textures import read_texture

        full = context.ctx.texture(context.size, 4, dtype="f4")
        draw = FullScreen(context.ctx, self.upsample, full)
        bind_resolved(self.upsample, context.input("dome_visibility"), context.output("out"), context)
        draw.draw()
        pixels = read_texture(full, components=4)
        draw.release()
        full.release()
        return pixels
