"""Package data: shaders/ and pipelines/ inside an installed wheel, else the repository's."""

from __future__ import annotations

from functools import cache
from importlib import resources
from pathlib import Path


@cache
def data_dir(name: str) -> Path:
    """Where the package's NAME folder is; fixed for the process (a program's sources ask for
    it once per included file: hundreds of times a graph)."""
    packaged = Path(str(resources.files("usdrender"))) / name
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parents[1] / name


def shader_dir() -> Path:
    return data_dir("shaders")


def pipeline_dir() -> Path:
    return data_dir("pipelines")


def builtin_pipelines() -> list[str]:
    return sorted(p.stem for p in pipeline_dir().glob("*.yaml"))
