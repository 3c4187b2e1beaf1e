"""FXAA on the display image (after OCIO, where FXAA's luma edges are perceptual); it takes
over the display AOV, so beauty.png is the anti-aliased image."""

from __future__ import annotations

from pydantic import Field

from usdrender.passes.base import FullScreenPass, Input, PassParams, TextureFormat
from usdrender.passes.display import DISPLAY_AOV


class FxaaPass(FullScreenPass):
    """Lottes' FXAA on the display-referred image; beauty.png is its result."""

    type_name = "fxaa"
    shader = "fxaa.frag"
    input_ports = (Input("source", description="display-referred image"),)
    output_format = TextureFormat(4, "f4")
    output_alias = "fxaa"
    aov = DISPLAY_AOV
    linear_inputs = frozenset({"source"})

    class Params(PassParams):
        edge_threshold: float = Field(0.125, ge=0.0, le=1.0, description="relative local contrast")
        edge_threshold_min: float = Field(0.0312, ge=0.0, le=1.0, description="absolute, dark areas")
        subpixel: float = Field(0.75, ge=0.0, le=1.0, description="sub-pixel blending amount")
