"""FXAA on the display image (after OCIO, where FXAA's luma edges are perceptual); it takes
over the display AOV, so beauty.png is the anti-aliased image."""

from __future__ import annotations

import numpy as np
from pydantic import Field

from usdrender.passes.base import Input, Output, PassParams, Reflection, RenderPass, TextureFormat
from usdrender.passes.display import DISPLAY_AOV


class FxaaPass(RenderPass):
    """Lottes' FXAA on the display-referred image; beauty.png is its result."""

    type_name = "fxaa"

    class Params(PassParams):
        edge_threshold: float = Field(0.125, ge=0.0, le=1.0, description="relative local contrast")
        edge_threshold_min: float = Field(0.0312, ge=0.0, le=1.0, description="absolute, dark areas")
        subpixel: float = Field(0.75, ge=0.0, le=1.0, description="sub-pixel blending amount")

    def reflect(self, features=None) -> Reflection:
        return Reflection(
            inputs=[Input("source", description="display-referred image")],
            outputs=[Output("out", TextureFormat(4, "f4"), primary=True, alias="fxaa",
                            description="the anti-aliased display image")],
            aovs=[DISPLAY_AOV])

    def setup(self, io) -> None:
        ctx = io.ctx
        self.draw = io.fullscreen(io.program("fullscreen.vert", "fxaa.frag"), io.output("out"))
        self.linear = io.own(ctx.sampler(filter=(ctx.LINEAR, ctx.LINEAR), repeat_x=False,
                                         repeat_y=False))

    def execute(self, io) -> None:
        prog = self.draw.program
        prog.texture("u_source", io.input("source"), sampler=self.linear)
        prog.uniforms(u_edge_threshold=self.params.edge_threshold,
                      u_edge_threshold_min=self.params.edge_threshold_min,
                      u_subpixel=self.params.subpixel)
        self.draw.draw()

    def read_aov(self, name: str, io) -> np.ndarray:
        return io.read(io.output("out"), components=3)
