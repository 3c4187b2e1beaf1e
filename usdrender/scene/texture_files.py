"""Texture images read with OpenImageIO, once per file per run (8/16-bit, half, float; grey,
grey+alpha, RGB, RGBA; PNG/JPEG/TIFF/EXR/...), including files inside .usdz packages."""

from __future__ import annotations

import contextlib
import os
import tempfile
from dataclasses import dataclass

import numpy as np
import OpenImageIO as oiio


@dataclass
class TextureImage:
    path: str
    pixels: np.ndarray  # H x W x C, top row first; uint8 for 8-bit files, else float32;
    #                     for UDIM sets L x H x W x C float32, one layer per tile
    eight_bit: bool
    wrap: tuple[str | None, str | None]  # from file metadata ("periodic", "clamp", "black", ...)
    tiles: tuple[int, ...] = ()  # UDIM tile numbers (1001, 1002, ...) of the layers

    @property
    def channels(self) -> int:
        return int(self.pixels.shape[-1])


class TextureFiles:
    """Cache of decoded texture files; a failed read is remembered with its reason. ``colour``
    converts textures into the working space (usdrender.scene.texture_colour); the built-in
    OCIO config (or $OCIO) and linear Rec.709 when not given."""

    def __init__(self, colour=None):
        self._images: dict[str, TextureImage | str] = {}
        self._converted: dict[tuple[str, str, tuple], TextureImage] = {}
        self._tmp: list[str] = []
        self._colour = colour

    @property
    def colour(self):
        if self._colour is None:
            from usdrender.scene.texture_colour import TextureColour

            self._colour = TextureColour()
        return self._colour

    def use_colour(self, colour) -> None:
        """Convert into ``colour``'s working space from now on (a session's renders may use
        other configs or working spaces; decoded files are kept, conversions are per space)."""
        self._colour = colour

    def converted(self, path: str, source: str) -> TextureImage | str:
        """The image converted from OCIO colour space ``source`` into the working space, as
        float32 (for UDIM sets every layer), decoded once per file and space."""
        key = (path, source, self.colour.key)
        if key not in self._converted:
            image = self.get(path)
            if isinstance(image, str):
                return image
            pixels = image.pixels.astype(np.float32) / (255.0 if image.eight_bit and not image.tiles
                                                       else 1.0)
            self._converted[key] = TextureImage(image.path, self.colour.convert(pixels, source),
                                                False, image.wrap, image.tiles)
        return self._converted[key]

    def get(self, path: str) -> TextureImage | str:
        """The image, or a one-line reason it could not be read."""
        if path not in self._images:
            self._images[path] = self._read(path)
        return self._images[path]

    def _local(self, path: str) -> str:
        """A readable file for ``path``; assets inside packages (a.usdz[tex.png]) are copied out."""
        if "[" not in path or os.path.exists(path):
            return path
        from pxr import Ar

        asset = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(path))
        if asset is None:
            return path
        data = bytes(asset.GetBuffer())
        fd, tmp = tempfile.mkstemp(suffix=os.path.splitext(path.rstrip("]"))[1])
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        self._tmp.append(tmp)
        return tmp

    def _read(self, path: str) -> TextureImage | str:
        if "<UDIM>" in path:
            return self._read_udim(path)
        local = self._local(path)
        if not os.path.exists(local):
            return "no such file"
        inp = oiio.ImageInput.open(local)
        if inp is None:
            return f"cannot read it ({' '.join(oiio.geterror().split())[:120]})"
        spec = inp.spec()
        eight_bit = spec.format == oiio.UINT8
        pixels = inp.read_image(format="uint8" if eight_bit else "float")
        inp.close()
        if pixels is None:
            return "cannot decode it"
        pixels = np.asarray(pixels)
        if pixels.ndim == 2:
            pixels = pixels[..., None]
        wrap = str(spec.getattribute("wrapmodes") or "")
        modes = (wrap.split(",") + [None, None])[:2] if wrap else [None, None]
        return TextureImage(path, np.ascontiguousarray(pixels[:, :, :4]), eight_bit, tuple(modes))

    def _read_udim(self, pattern: str) -> TextureImage | str:
        """Tiles 1001-1100 of a <UDIM> path, resized to the largest tile, as layers."""
        found = []
        for tile in range(1001, 1101):
            path = pattern.replace("<UDIM>", str(tile))
            if os.path.exists(path):
                image = self._read(path)
                if isinstance(image, str):
                    return f"tile {tile}: {image}"
                found.append((tile, image))
        if not found:
            return "no UDIM tiles (1001-1100) found"
        h = max(img.pixels.shape[0] for _, img in found)
        w = max(img.pixels.shape[1] for _, img in found)
        c = max(img.channels for _, img in found)
        layers = []
        for _, img in found:
            px = img.pixels.astype(np.float32) / (255.0 if img.eight_bit else 1.0)
            if px.shape[2] < c:  # grey tiles among colour ones
                px = np.concatenate([np.repeat(px[..., :1], min(3, c), -1),
                                     np.ones(px.shape[:2] + (c - min(3, c),), np.float32)], -1)[..., :c]
            if px.shape[:2] != (h, w):
                buf = oiio.ImageBufAlgo.resize(oiio.ImageBuf(np.ascontiguousarray(px)),
                                               roi=oiio.ROI(0, w, 0, h, 0, 1, 0, c))
                px = np.asarray(buf.get_pixels(oiio.FLOAT)).reshape(h, w, c)
            layers.append(px)
        first = found[0][1]
        return TextureImage(pattern, np.stack(layers), first.eight_bit, first.wrap,
                            tuple(t for t, _ in found))

    def close(self) -> None:
        for tmp in self._tmp:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        self._tmp.clear()
