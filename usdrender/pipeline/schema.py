"""The pipeline file's settings as pydantic models (pure data: no GL, no USD, no OCIO)."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator

from usdrender.passes.base import refuse_bools_for_numbers

MAX_SIDE = 16384  # GL_MAX_TEXTURE_SIZE on llvmpipe and common GPUs
# USD colours are linear Rec.709 unless a stage says otherwise; scene_linear is the fallback.
DEFAULT_WORKING_SPACE = "Linear Rec.709 (sRGB)"


def parse_resolution(value: Any) -> tuple[int, int]:
    if isinstance(value, str):
        parts = value.lower().split("x")
        if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
            raise ValueError(f"expected WIDTHxHEIGHT such as 1920x1080, got {value!r}")
        value = [int(p) for p in parts]
    if not isinstance(value, (list, tuple)) or len(value) != 2 or not all(
            isinstance(v, int) and not isinstance(v, bool) for v in value):
        raise ValueError(f"expected [width, height] or 'WxH', got {value!r}")
    w, h = value
    if not (1 <= w <= MAX_SIDE and 1 <= h <= MAX_SIDE):
        raise ValueError(f"each side must be between 1 and {MAX_SIDE} pixels, got {w}x{h}")
    return int(w), int(h)


class ColourSettings(BaseModel):
    """OpenColorIO settings: config, display and view of beauty.png, the working space."""

    model_config = ConfigDict(extra="forbid")

    config: str | None = Field(None, description="OCIO config; null: $OCIO, else ocio://default")
    display: str | None = Field(None, description="null: the config's default display")
    view: str | None = Field(None, description="null: the config's default view (its "
                             "un-tone-mapped view after our own tone map)")
    working_space: str = Field(DEFAULT_WORKING_SPACE, description="colour space shading happens in")


class OutputSettings(BaseModel):
    model_config = ConfigDict(extra="forbid")

    exr_precision: str = Field("half", pattern="^(half|float)$",
                               description="colour AOVs; depth and position are always float")
    compression: str = Field("zip", pattern="^(none|zip|zips|piz|dwaa|dwab|rle)$")


class PipelineFile(BaseModel):
    """A pipeline file after ``extends`` is applied; ``passes`` are checked per pass type."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    version: int = Field(1, ge=1, le=1)
    resolution: tuple[int, int] = Field((960, 540), description="[width, height] or 'WxH'")
    ssaa: int = Field(1, ge=1, le=4, description="render every pass at N x and box-filter down")
    passes: list[dict[str, Any]] = Field(min_length=1, description=(
        "in order; each item is {TYPE: {parameters}} or {name: NAME, type: TYPE, parameters...}"))
    aovs: list[str] = Field(default_factory=lambda: ["depth", "normal", "albedo", "lighting"],
                            description="AOVs written besides beauty.exr and beauty.png")
    colour: ColourSettings = Field(default_factory=ColourSettings)
    output: OutputSettings = Field(default_factory=OutputSettings)

    @field_validator("*", mode="before")
    @classmethod
    def _no_bools_for_numbers(cls, value, info: ValidationInfo):
        return refuse_bools_for_numbers(cls, value, info.field_name)  # `ssaa: true` is not 1

    @field_validator("resolution", mode="before")
    @classmethod
    def _resolution(cls, v):
        return parse_resolution(v)

    @model_validator(mode="after")
    def _ssaa_fits(self):
        if max(self.resolution) * self.ssaa > MAX_SIDE:
            raise ValueError(f"ssaa: {self.ssaa} x {max(self.resolution)} pixels exceeds the "
                             f"largest texture side, {MAX_SIDE}")
        return self
