"""Scene layer: reads USD into plain numpy data. Imports pxr, never GL. The plain-data types
(usdrender.scene.types) import neither, so this package loads pxr only when its readers are
used."""

from __future__ import annotations

from usdrender.scene.types import DISTANT, SPHERE, Camera, Light, LightSet, Material, Mesh, Scene

_READERS = {"extract_scene", "open_stage", "resolve_time"}

__all__ = ["DISTANT", "SPHERE", "Camera", "Light", "LightSet", "Material", "Mesh", "Scene",
           "extract_scene", "open_stage", "resolve_time"]


def __getattr__(name: str):
    if name in _READERS:
        from usdrender.scene import extract

        return getattr(extract, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
