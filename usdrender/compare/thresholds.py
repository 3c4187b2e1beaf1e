"""Pass/warn/fail thresholds per AOV name pattern, from YAML, validated with pydantic.

The keys follow idiff (`fail`, `failpercent`, `warn`, `warnpercent`, `hardfail`) so people who
know OpenImageIO's tool read them the same way, plus bounds on whole-image metrics
(`max_abs`, `mean_abs`, `rms`, `psnr`, `flip_mean`, `flip_warn`)."""

from __future__ import annotations

import fnmatch
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from usdrender.errors import EXIT_UNUSABLE, InputError, UnusableInputError
from usdrender.pipeline import pydantic_message
from usdrender.pipeline.source import Located, line_map, read_yaml

EXIT_UNREADABLE = EXIT_UNUSABLE

# What an image is decides how it is compared: display-referred images perceptually with LDR
# FLIP, scene-linear colour with HDR FLIP, everything else (depth, normals, ids) numerically.
Kind = Literal["display", "colour", "data"]


class ConfigError(UnusableInputError):
    """The thresholds file cannot be used: treated like unreadable input (exit 4)."""


class Thresholds(BaseModel):
    """Every key is optional in the file; unset keys keep the defaults of the image's kind."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    # per pixel: a pixel's error is its largest channel error
    fail: float = Field(0.02, ge=0)          # a pixel with error > fail is a failing pixel
    failpercent: float = Field(1.0, ge=0, le=100)  # the image fails above this % failing pixels
    warn: float = Field(0.005, ge=0)
    warnpercent: float = Field(1.0, ge=0, le=100)
    hardfail: float | None = Field(None, ge=0)  # any one pixel above this fails the image
    # any cluster x cluster block of pixels all over `fail` fails the image: idiff fails a changed
    # area however small (any pixel over 1e-6); this does too, while the thin lines of edge
    # pixels that two GL implementations rasterise differently (one pixel wide) still pass
    cluster: int | None = Field(None, ge=1, le=64)
    # relative: pixel error = |test - ref| / max(|ref|, 1), so HDR highlights and far depths are
    # judged relative to their size while values up to 1 keep absolute errors
    relative: bool = False
    # whole-image bounds (None: not checked); fail when exceeded (psnr: when below)
    max_abs: float | None = Field(None, ge=0)
    mean_abs: float | None = Field(None, ge=0)
    rms: float | None = Field(None, ge=0)
    psnr: float | None = None
    flip_mean: float | None = Field(None, ge=0, le=1)
    flip_warn: float | None = Field(None, ge=0, le=1)
    # FLIP mode: auto = LDR for display images, HDR for scene-linear colour, off for data
    flip: Literal["auto", "ldr", "hdr", "off"] = "auto"

    @field_validator("flip", mode="before")
    @classmethod
    def _yaml_booleans(cls, v):
        # YAML 1.1 reads a bare `off` as false (and `on` as true)
        return {False: "off", True: "auto"}.get(v, v) if isinstance(v, bool) else v


# Documented in docs/compare.md. Chosen so llvmpipe and GPU drivers agree (a few edge pixels that
# rasterise differently, one 8-bit code value or one half-float ulp of rounding) while a
# flipped, shifted or darkened image, or one in the wrong colour space, fails.
DEFAULTS: dict[str, dict] = {
    "display": {"fail": 0.02, "failpercent": 1.0, "warn": 0.008, "warnpercent": 1.0,
                "cluster": 3, "flip_mean": 0.02, "flip_warn": 0.01},
    "colour": {"fail": 0.02, "failpercent": 1.0, "warn": 0.005, "warnpercent": 1.0,
               "cluster": 3, "relative": True, "flip_mean": 0.02, "flip_warn": 0.01},
    "data": {"fail": 4e-3, "failpercent": 1.0, "warn": 2e-3, "warnpercent": 1.0, "cluster": 3,
             "relative": True},
}


@dataclass
class Rule:
    pattern: str
    values: dict


class ThresholdConfig:
    """Rules in file order; every rule whose pattern matches an AOV applies, later keys win."""

    def __init__(self, rules: list[Rule] | None = None, source: str | None = None):
        self.rules = rules or []
        self.source = source

    def for_aov(self, name: str, kind: Kind) -> Thresholds:
        values = dict(DEFAULTS[kind])
        for rule in self.rules:
            if matches(rule.pattern, name):
                values.update(rule.values)
        return Thresholds(**values)


def matches(pattern: str, name: str) -> bool:
    """A pattern with a '/' matches the relative path, one without matches the file name, so
    `depth*` covers `shot/depth.0001.exr`."""
    target = name if "/" in pattern else name.rsplit("/", 1)[-1]
    return fnmatch.fnmatchcase(target, pattern)


def load_thresholds(path: str | Path | None) -> ThresholdConfig:
    if path is None:
        return ThresholdConfig()
    source = str(path)
    try:
        raw, node = read_yaml(Path(path), "thresholds file")
    except InputError as exc:  # exit 4 here: 2 means a failed comparison
        raise ConfigError(str(exc)) from None
    if raw is None:
        return ThresholdConfig(source=source)
    where = Located(raw, {p: (source, line) for p, line in line_map(node).items()}, {}, source)
    if not isinstance(raw, dict):
        raise ConfigError(f"{source}: a thresholds file maps AOV name patterns to settings, e.g. "
                          "'depth*: {max_abs: 1e-4}'")
    rules = []
    for pattern, values in raw.items():
        if not isinstance(values, dict):
            raise _config_error(where, (pattern,), "expected a mapping of threshold keys, e.g. "
                                "{fail: 0.01}")
        try:
            Thresholds.model_validate(values)
        except ValidationError as exc:
            err = exc.errors()[0]
            message = pydantic_message(err)
            if err["type"] == "extra_forbidden":
                message += f" (keys: {', '.join(Thresholds.model_fields)})"
            raise _config_error(where, (pattern, *err["loc"]), message) from None
        rules.append(Rule(str(pattern), dict(values)))
    return ThresholdConfig(rules, source)


def _config_error(where: Located, loc: tuple, message: str) -> ConfigError:
    return ConfigError(str(where.error(loc, message)))
