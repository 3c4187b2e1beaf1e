"""Multi-layer EXR files: several AOVs in one file, a layer per AOV, as husk and Karma write
them and Nuke reads them (one Read node, a layer per AOV).

Channel names follow Nuke's ``layer.channel``: the first colour AOV (beauty) is the file's
``R G B A``; a channel already named with a layer (``N.x``, ``P.x``, ``CryptoObject00.R``) keeps
its name; ``Z`` and the ID channels (``primId``, ``instanceId``, ``elementId``) stay bare, as
Nuke's depth channel and Storm's AOV names are; every other channel is prefixed with its
layer's name (``albedo.R``, ``ssao.ao``, ``material.roughness``). A name that two layers would
both use gets its own layer's prefix.

Each channel keeps its own type (OpenEXR's per-channel pixel types): half or float as its AOV
(or RenderVar dataType) asks, uint32 for integer AOVs, whose bits are exact
(usdrender/output/exr_uint.py)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SINGLE_FILE = "render.exr"  # --aov-file single's file
STANDALONE = ("Z", "primId", "instanceId", "elementId")
INTEGER_PRECISIONS = ("uint32", "uint")


@dataclass
class Layer:
    name: str  # the AOV's (or RenderVar's) name: the channels' prefix
    image: object  # AovImage: pixels, channels
    spec: object  # AovSpec
    precision: str | None  # a RenderVar's half / float; None: the AOV's own


def is_integer(spec, pixels: np.ndarray) -> bool:
    return getattr(spec, "precision", None) in INTEGER_PRECISIONS or pixels.dtype.kind in "ui"


def channel_format(spec, pixels: np.ndarray, default: str, asked: str | None = None) -> str:
    """uint32 for integer AOVs; else what a RenderVar asks, else float where the AOV needs it
    (depth, position), else the output's EXR precision."""
    if is_integer(spec, pixels):
        return "uint32"
    if asked is not None:
        return asked
    return "float" if spec.precision == "float" else default


def as_float32(pixels: np.ndarray) -> np.ndarray:
    """One float32 array for any AOV: integer pixels as their uint32 bits (the EXR writer's
    convention for uint32 channels)."""
    if pixels.dtype.kind in "ui":
        return np.ascontiguousarray(pixels, dtype=np.uint32).view(np.float32)
    return np.ascontiguousarray(pixels, dtype=np.float32)


def layer_names(layer: str, channels: tuple[str, ...], first_colour: bool) -> tuple[str, ...]:
    if first_colour:
        return channels
    return tuple(c if "." in c or c in STANDALONE else f"{layer}.{c}" for c in channels)


def assemble(layers: list[Layer], default: str
             ) -> tuple[np.ndarray, tuple[str, ...], tuple[str, ...], dict[str, list[str]]]:
    """The file's pixels (float32, integer channels as bits), channel names, per-channel types
    and the channels of each layer."""
    pixels, channels, formats, by_layer = [], [], [], {}
    colour_taken = False
    for layer in layers:
        image = layer.image
        first = not colour_taken and layer.spec.kind in ("colour", "display") \
            and image.channels[:1] == ("R",)
        colour_taken |= first
        names = layer_names(layer.name, tuple(image.channels), first)
        if set(names) & set(channels):
            names = tuple(f"{layer.name}.{c.rsplit('.', 1)[-1]}" for c in image.channels)
        fmt = channel_format(layer.spec, image.pixels, default, layer.precision)
        pixels.append(as_float32(image.pixels))
        channels += names
        formats += [fmt] * len(names)
        by_layer[layer.name] = list(names)
    return np.concatenate(pixels, axis=-1), tuple(channels), tuple(formats), by_layer
