"""Tone mapping: exposure in stops, then a tone curve (Reinhard and the usual real-time
operators; formulas in shaders/tonemap.frag)."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from usdrender.passes.base import AovSpec, FullScreenPass, Input, PassParams, Reflection, TextureFormat

OPERATORS = {"none": 0, "reinhard": 1, "reinhard_extended": 2, "aces_fitted": 3,
             "khronos_pbr_neutral": 4, "agx": 5}
Operator = Literal["reinhard", "reinhard_extended", "aces_fitted", "khronos_pbr_neutral", "agx", "none"]


class TonemapPass(FullScreenPass):
    """Exposure (stops) and a tone curve on the HDR image; its input is the beauty AOV."""

    type_name = "tonemap"
    shader = "tonemap.frag"
    input_ports = (Input("source", description="HDR image to tone map (the beauty AOV)"),)
    output_format = TextureFormat(4, "f4")
    output_alias = "tonemapped"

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
        refl = super().reflect(features)
        refl.aovs = [
            AovSpec("beauty", ("R", "G", "B", "A"), "colour",
                    sources=("color", "Ci", "C.*", "beauty", "rgba"),
                    description="scene-linear HDR image before tone mapping, A = coverage"),
            AovSpec("tonemapped", ("R", "G", "B", "A"), "colour",
                    description="after exposure and the tone curve, before the display")]
        return refl

    def uniforms(self, context) -> dict[str, object]:
        p = self.params
        return {"u_exposure_scale": 2.0 ** p.exposure, "u_operator": OPERATORS[p.operator],
                "u_white_point": p.white_point}

    def read_aov(self, name: str, context) -> np.ndarray:
        return context.read(context.output("out") if name == "tonemapped" else context.input("source"))
