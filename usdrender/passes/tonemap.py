"""Tone mapping: exposure in stops, then a tone curve (the lecture's Reinhard and the usual
real-time operators; formulas in shaders/tonemap.frag)."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from usdrender.passes.base import AovSpec, Input, Output, PassParams, Reflection, RenderPass, TextureFormat

OPERATORS = {"none": 0, "reinhard": 1, "reinhard_extended": 2, "aces_fitted": 3,
             "khronos_pbr_neutral": 4, "agx": 5}
Operator = Literal["reinhard", "reinhard_extended", "aces_fitted", "khronos_pbr_neutral", "agx", "none"]


class TonemapPass(RenderPass):
    """Exposure (stops) and a tone curve on the HDR image; its input is the beauty AOV."""

    type_name = "tonemap"

    class Params(PassParams):
        operator: Operator = Field("reinhard", description=(
            "L / (1 + L) per channel, and the usual real-time curves; none: leave it to the "
            "OCIO view"))
        exposure: float = Field(0.0, ge=-32.0, le=32.0, description="stops")
        white_point: float = Field(4.0, gt=0.0, le=1e6, description="reinhard_extended: maps to 1")

    @property
    def tone_maps(self) -> bool:
        return self.params.operator != "none"

    def reflect(self, features=None) -> Reflection:
        return Reflection(
            inputs=[Input("source", description="HDR image to tone map (the beauty AOV)")],
            outputs=[Output("out", TextureFormat(4, "f4"), primary=True, alias="tonemapped",
                            description="after exposure and the tone curve")],
            aovs=[AovSpec("beauty", ("R", "G", "B", "A"), "colour",
                          sources=("color", "Ci", "C.*", "beauty", "rgba"),
                          description="scene-linear HDR image before tone mapping, A = coverage"),
                  AovSpec("tonemapped", ("R", "G", "B", "A"), "colour",
                          description="after exposure and the tone curve, before the display")])

    def setup(self, io) -> None:
        self.draw = io.fullscreen(io.program("fullscreen.vert", "tonemap.frag"), io.output("out"))

    def execute(self, io) -> None:
        prog = self.draw.program
        prog.texture("u_hdr", io.input("source"))
        prog.uniforms(u_exposure_scale=2.0 ** self.params.exposure,
                      u_operator=OPERATORS[self.params.operator],
                      u_white_point=self.params.white_point)
        self.draw.draw()

    def read_aov(self, name: str, io) -> np.ndarray:
        return io.read(io.output("out") if name == "tonemapped" else io.input("source"))
