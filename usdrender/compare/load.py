"""Reading one AOV for comparison: pixels as float32, channel names, and what kind of image it is."""

from __future__ import annotations

import contextlib
import os
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from usdrender.compare.thresholds import EXIT_UNREADABLE, Kind
from usdrender.errors import UsdRenderError

COLOUR_CHANNELS = ("R", "G", "B")


class UnreadableError(UsdRenderError):
    exit_code = EXIT_UNREADABLE


@dataclass
class Image:
    path: Path
    pixels: np.ndarray  # float32 H x W x C over the display window; integers normalised to [0, 1]
    channels: tuple[str, ...]
    kind: Kind
    colorspace: str | None
    # uint32 channels (IDs) by name, their exact values; ``pixels`` holds them as float32
    ints: dict[str, np.ndarray] = field(default_factory=dict, repr=False)

    @property
    def size(self) -> tuple[int, int]:
        return self.pixels.shape[1], self.pixels.shape[0]

    def take(self, names: tuple[str, ...]) -> np.ndarray:
        """Channels by name: EXR readers sort channels alphabetically."""
        return np.stack([self.pixels[..., self.channels.index(n)] for n in names], axis=-1)

    @property
    def rgb(self) -> tuple[str, ...] | None:
        """The colour channels FLIP sees (never alpha: the binding mishandles RGBA)."""
        if all(c in self.channels for c in COLOUR_CHANNELS):
            return COLOUR_CHANNELS
        if self.kind == "display" and len(self.channels) in (1, 2):  # grey (+ alpha) PNG
            return (self.channels[0],) * 3
        return None


def classify(spec: oiio.ImageSpec, channels: tuple[str, ...]) -> Kind:
    """8- and 16-bit files (PNG) are display-referred; float files with R, G, B are
    scene-linear colour; anything else (Z, N.x, P.x, roughness, uint32 ids) is data."""
    if spec.format.basetype in (oiio.UINT8, oiio.UINT16, oiio.INT8, oiio.INT16):
        return "display"
    return "colour" if all(c in channels for c in COLOUR_CHANNELS) else "data"


def load(path: Path) -> Image:
    try:
        inp = oiio.ImageInput.open(str(path))
    except Exception as exc:  # OIIO raises for some broken headers instead of returning None
        raise UnreadableError(f"{path}: cannot read image ({exc})") from None
    if inp is None:
        message = oiio.geterror().strip().splitlines()
        raise UnreadableError(f"{path}: cannot read image ({message[0] if message else 'unknown format'})")
    spec = inp.spec()
    with _quiet_stderr():
        pixels = inp.read_image(format="float")
    message = inp.geterror()
    inp.close()
    if pixels is None or message:
        first = message.strip().splitlines()[0] if message.strip() else "no pixels"
        raise UnreadableError(f"{path}: cannot read image ({first})")
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    channels = tuple(spec.channelnames)
    ints = _uint_channels(path, spec, channels)
    for name, values in ints.items():  # read as float, OpenImageIO scales integers to [0, 1]
        pixels[..., channels.index(name)] = values
    pixels = _in_display_window(path, spec, pixels)
    ints = {n: _in_display_window(path, spec, v[..., None].astype(np.float64))[..., 0].astype(np.uint32)
            for n, v in ints.items()}
    return Image(path, pixels, channels, classify(spec, channels),
                 spec.getattribute("oiio:ColorSpace") or None, ints)


def _uint_channels(path: Path, spec: oiio.ImageSpec, channels: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The EXR's uint32 channels, read as integers (exact, where float would round them)."""
    if path.suffix.lower() != ".exr":
        return {}
    formats = [f.basetype for f in spec.channelformats] or [spec.format.basetype] * len(channels)
    wanted = [i for i, f in enumerate(formats) if f == oiio.UINT32]
    if not wanted:
        return {}
    inp = oiio.ImageInput.open(str(path))
    try:
        return {channels[i]: np.asarray(inp.read_image(0, 0, i, i + 1, oiio.TypeUInt))[..., 0]
                for i in wanted}
    finally:
        inp.close()


def _window(x: int, y: int, width: int, height: int) -> str:
    return f"({x}, {y})-({x + width - 1}, {y + height - 1})"  # corners, as exrheader shows them


def _in_display_window(path: Path, spec: oiio.ImageSpec, pixels: np.ndarray) -> np.ndarray:
    """An EXR's pixels cover its data window, which may start anywhere and cover only part of
    the display window (the frame): they are placed in the display window's coordinates, so
    two images of the same frame line up whatever their data windows, and a pixel outside the
    data window is 0, as OpenEXR defines it. Pixels beyond the display window (overscan) have
    no place there: such an image is refused (exit 4)."""
    data = (spec.x, spec.y, spec.width, spec.height)
    full = (spec.full_x, spec.full_y, spec.full_width, spec.full_height)
    if data == full or spec.full_width <= 0 or spec.full_height <= 0:
        return pixels
    x0, y0 = spec.x - spec.full_x, spec.y - spec.full_y
    if x0 < 0 or y0 < 0 or x0 + spec.width > spec.full_width or y0 + spec.height > spec.full_height:
        raise UnreadableError(f"{path}: data window {_window(*data)} reaches outside the display "
                              f"window {_window(*full)}; only a data window inside the display "
                              "window can be compared")
    out = np.zeros((spec.full_height, spec.full_width, pixels.shape[2]), np.float32)
    out[y0:y0 + spec.height, x0:x0 + spec.width] = pixels
    return out


_quiet = {"lock": threading.Lock(), "depth": 0, "saved": -1}


@contextlib.contextmanager
def _quiet_stderr():
    """libpng prints its own error line on fd 2 before OIIO reports it; keep stderr to our one
    line (OIIO's geterror() still carries the message). fd 2 is the process's: compare reads
    pairs on several threads, so the first to enter silences it and the last to leave restores
    it (each saving and restoring on its own would restore another's silenced fd for good)."""
    with _quiet["lock"]:
        if _quiet["depth"] == 0:
            _quiet["saved"] = os.dup(2)
            with open(os.devnull, "w") as null:
                os.dup2(null.fileno(), 2)
        _quiet["depth"] += 1
    try:
        yield
    finally:
        with _quiet["lock"]:
            _quiet["depth"] -= 1
            if _quiet["depth"] == 0:
                os.dup2(_quiet["saved"], 2)
                os.close(_quiet["saved"])
