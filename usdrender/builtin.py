"""The data that ships with usdrender (built-in pipelines, shaders), found without importing
OpenGL, so the command line can name and check pipelines before any heavy import."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from usdrender.errors import InputError


def data_dir(name: str) -> Path:
    """``name`` (pipelines, shaders) inside an installed wheel, else the repository's folder."""
    packaged = Path(str(resources.files("usdrender"))) / name
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parents[1] / name


def builtin_pipelines() -> list[str]:
    """Names of the built-in pipelines, `default` first."""
    names = sorted(p.stem for p in data_dir("pipelines").glob("*.yaml"))
    return sorted(names, key=lambda n: n != "default")


def resolve_pipeline_path(name: str | None) -> Path:
    """A file path, or the name of a built-in pipeline (default, forward, ...)."""
    builtin = data_dir("pipelines")
    if name is None:
        return builtin / "default.yaml"
    path = Path(name)
    if path.exists():
        return path
    candidate = builtin / (name if name.endswith((".yaml", ".yml")) else f"{name}.yaml")
    if candidate.exists() and path.parent == Path("."):
        return candidate
    raise InputError(f"{name}: no such pipeline file (built-in pipelines: "
                     f"{', '.join(builtin_pipelines())})")
