"""Texture colour spaces through OpenColorIO: what a texture's authored colour space (UsdUVTexture
``sourceColorSpace``, the ``colorSpace`` metadata of its file attribute, a MaterialX
``colorspace``) means for decoding it into the renderer's working space.

Every texture gets one of three decodes:

- ``"linear"``: the texel values are used as they are (``raw``, data colour spaces, the working
  space itself, and ``auto`` for anything but 8-bit colour images);
- ``"srgb"``: the hardware's sRGB decode, before filtering (``sRGB``, an sRGB-texture colour
  space, and ``auto`` for 8-bit colour images as Storm has it), when the working space is
  linear Rec.709;
- an OCIO colour space name: converted into the working space with OCIO's CPU processor when
  the file is decoded (ACEScg, Display P3, gamma-encoded spaces, sRGB under another working
  space, ...).
"""

from __future__ import annotations

import os

import numpy as np
import PyOpenColorIO as ocio

DEFAULT_CONFIG = "ocio://default"
DEFAULT_WORKING_SPACE = "Linear Rec.709 (sRGB)"
# UsdUVTexture sourceColorSpace tokens; anything else is looked up in the OCIO config
TOKENS = ("auto", "raw", "sRGB")
SRGB_TEXTURE = "srgb_texture"  # the MaterialX / OCIO CG config name of the sRGB texture space
LINEAR = "linear"
SRGB = "srgb"
# What a config (a missing or broken file, a LUT it names that is missing) makes OCIO raise:
# ExceptionMissingFile is not a subclass of ocio.Exception.
OCIO_ERRORS = (ocio.Exception, ocio.ExceptionMissingFile)


class TextureColour:
    """One OCIO config and working space for every texture of a render."""

    def __init__(self, config: ocio.Config | None = None, working_space: str = DEFAULT_WORKING_SPACE):
        if config is None:
            config = ocio.Config.CreateFromFile(os.environ.get("OCIO") or DEFAULT_CONFIG)
        self.config = config
        found = config.getColorSpace(working_space)
        self.working = found.getName() if found else working_space
        srgb = config.getColorSpace(SRGB_TEXTURE)
        self._srgb = srgb.getName() if srgb else None
        lin = config.getColorSpace("lin_rec709")
        # the hardware decode is exact only into linear Rec.709
        self._hardware_srgb = bool(lin) and lin.getName() == self.working
        self._processors: dict[str, ocio.CPUProcessor] = {}
        # what a conversion depends on: converted images are cached under it
        self.key = (config.getCacheID(), self.working)

    def known(self, name: str) -> bool:
        """Whether ``name`` is a sourceColorSpace token or a colour space (or alias) of the config."""
        return name in TOKENS or self.config.getColorSpace(name) is not None

    def decode(self, name: str, eight_bit: bool, channels: int, colour: bool = True) -> str:
        """LINEAR, SRGB or the OCIO name to convert from, for a texture tagged ``name`` (a token
        or an OCIO name). ``colour``: the texture feeds a colour; tags on data (normals,
        roughness, ...) are not applied, only the sRGB decode of ``sRGB`` and ``auto``."""
        if name == "auto":
            name = "sRGB" if eight_bit and channels >= 3 else "raw"
        if name == "raw":
            return LINEAR
        if name == "sRGB":
            name = self._srgb or name
            if name == "sRGB":  # a config without an sRGB texture space
                return SRGB
        space = self.config.getColorSpace(name)
        if space is None or space.isData() or space.getName() == self.working:
            return LINEAR
        if space.getName() == self._srgb and (self._hardware_srgb or not colour):
            return SRGB
        return space.getName() if colour else LINEAR

    def convert(self, pixels: np.ndarray, source: str) -> np.ndarray:
        """Float32 pixels (..., C) from ``source`` into the working space; grey images become
        RGB, alpha is kept."""
        if source not in self._processors:
            self._processors[source] = self.config.getProcessor(
                source, self.working).getDefaultCPUProcessor()
        px = np.asarray(pixels, dtype=np.float32)
        c = px.shape[-1]
        rgb = np.repeat(px[..., :1], 3, axis=-1) if c < 3 else px[..., :3]
        rgb = np.ascontiguousarray(rgb, dtype=np.float32).reshape(-1, 1, 3)
        self._processors[source].applyRGB(rgb)
        rgb = rgb.reshape(px.shape[:-1] + (3,))
        alpha = px[..., 3:4] if c == 4 else px[..., 1:2] if c == 2 else None
        return np.ascontiguousarray(rgb if alpha is None else np.concatenate([rgb, alpha], axis=-1))
