"""EXR and PNG writing with OpenImageIO.

Files are reproducible: the same input gives the same bytes. OpenImageIO stamps the current
time into every EXR (DateTime, OpenEXR's capDate); here that is the time SOURCE_DATE_EPOCH
gives (the reproducible-builds convention), and no time at all without it."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from usdrender.errors import InputError


def file_datetime() -> str:
    """The DateTime to record: SOURCE_DATE_EPOCH as an EXIF date (UTC), else "" (none)."""
    value = os.environ.get("SOURCE_DATE_EPOCH", "").strip()
    if not value:
        return ""
    try:
        seconds = int(value)
        return time.strftime("%Y:%m:%d %H:%M:%S", time.gmtime(seconds))
    except (ValueError, OverflowError, OSError):
        raise InputError(f"SOURCE_DATE_EPOCH={value}: expected whole seconds since 1970-01-01 "
                         "UTC, e.g. $(git log -1 --format=%ct)") from None


def write_exr(path: Path, pixels: np.ndarray, channels: tuple[str, ...], precision: str = "half",
              compression: str = "zip", metadata: dict | None = None) -> None:
    h, w, c = pixels.shape
    spec = oiio.ImageSpec(w, h, c, {"half": "half", "uint32": "uint"}.get(precision, "float"))
    spec.channelnames = tuple(channels)
    spec.attribute("compression", compression)
    spec.attribute("DateTime", file_datetime())  # "" keeps OpenImageIO from stamping the time
    for key, value in (metadata or {}).items():
        if isinstance(value, np.ndarray) and value.shape == (4, 4):
            spec.attribute(key, oiio.TypeMatrix, tuple(float(v) for v in value.reshape(-1)))
        elif isinstance(value, float):
            spec.attribute(key, float(value))
        else:
            spec.attribute(key, str(value))
    # uint32 pixels (IDs) are written as they are: through float32 they would lose bits
    dtype = np.uint32 if precision == "uint32" else np.float32
    _write(path, spec, np.ascontiguousarray(pixels, dtype=dtype))


def write_png(path: Path, pixels: np.ndarray, metadata: dict | None = None) -> None:
    """pixels: uint8 or float in [0, 1], already display-encoded."""
    if pixels.dtype != np.uint8:
        pixels = np.clip(np.rint(pixels * 255.0), 0, 255).astype(np.uint8)
    h, w, c = pixels.shape
    spec = oiio.ImageSpec(w, h, c, "uint8")
    for key, value in (metadata or {}).items():
        spec.attribute(key, str(value))
    _write(path, spec, np.ascontiguousarray(pixels))


def _write(path: Path, spec: oiio.ImageSpec, pixels: np.ndarray) -> None:
    out = oiio.ImageOutput.create(str(path))
    if out is None or not out.open(str(path), spec):
        message = oiio.geterror() if out is None else out.geterror()
        raise InputError(f"{path}: cannot write image ({message})")
    ok = out.write_image(pixels)
    message = out.geterror()
    out.close()
    if not ok:
        raise InputError(f"{path}: cannot write image ({message})")


def read_image(path: Path) -> tuple[np.ndarray, tuple[str, ...], oiio.ImageSpec]:
    """Pixels (float32 H x W x C), channel names and spec of an image file."""
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise InputError(f"{path}: cannot read image ({oiio.geterror()})")
    spec = inp.spec()
    pixels = inp.read_image(format="float")
    inp.close()
    return np.asarray(pixels, dtype=np.float32), tuple(spec.channelnames), spec


def channels_by_name(path: Path, names: tuple[str, ...]) -> np.ndarray:
    """Look channels up by name: EXR readers sort channels alphabetically."""
    pixels, channels, _ = read_image(path)
    return np.stack([pixels[..., channels.index(n)] for n in names], axis=-1)
