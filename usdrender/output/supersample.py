"""The SSAA resolve: AOVs rendered at N x the output resolution, filtered down before writing."""

from __future__ import annotations

import numpy as np

from usdrender.passes.base import AovImage


def resolve(image: AovImage, factor: int, nearest: bool) -> AovImage:
    """Box filter over each factor x factor block (for the display image: in display space,
    before quantizing, the usual SSAA resolve); ``nearest`` AOVs (depth, position, normals)
    keep the block's sample nearest the pixel centre."""
    if factor == 1:
        return image
    h, w, c = image.pixels.shape
    if nearest:  # integer AOVs (IDs) keep their type: a float32 would round them past 2**24
        pixels = image.pixels[factor // 2::factor, factor // 2::factor]
        return AovImage(image.name, np.ascontiguousarray(pixels), image.channels, image.precision)
    blocks = image.pixels.astype(np.float64).reshape(h // factor, factor, w // factor, factor, c)
    pixels = blocks.mean(axis=(1, 3))
    return AovImage(image.name, np.ascontiguousarray(pixels, dtype=np.float32), image.channels,
                    image.precision)
