"""Compiled shaders cached across processes by the GL driver's own disk cache: Mesa's
(llvmpipe and the Mesa GPU drivers) and NVIDIA's. `--shader-cache DIR` (or
$USDRENDER_SHADER_CACHE) points both at one folder, which a farm can share and
`usdrender warmup` can fill ahead of time. Drivers read these variables when they load, so
this must run before the process makes its first GL context."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from usdrender.errors import InputError

ENV = "USDRENDER_SHADER_CACHE"


def driver_variables(folder: Path) -> dict[str, str]:
    return {
        "MESA_SHADER_CACHE_DIR": str(folder),  # Mesa 19.3 and newer
        "MESA_GLSL_CACHE_DIR": str(folder),  # older Mesa
        "MESA_SHADER_CACHE_DISABLE": "false",
        "__GL_SHADER_DISK_CACHE": "1",  # NVIDIA
        "__GL_SHADER_DISK_CACHE_PATH": str(folder),
        "__GL_SHADER_DISK_CACHE_SKIP_CLEANUP": "1",
    }


def use_shader_cache(path: str | None, what: str = "--shader-cache") -> Path | None:
    """Point the driver's shader cache at ``path`` (made if missing; it must be writable)."""
    if path is None:
        path = os.environ.get(ENV) or None
        what = f"${ENV}"
    if path is None:
        return None
    folder = Path(path).expanduser()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".usdrender-probe-", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise InputError(f"{what} {path}: not a writable folder ({exc.strerror})") from None
    folder = folder.resolve()
    os.environ.update(driver_variables(folder))
    return folder


def cache_files(folder: Path) -> int:
    """How many files the driver keeps in ``folder``."""
    return sum(1 for p in folder.rglob("*") if p.is_file())
