"""Triangulated meshes kept across the frames of a range: a mesh none of whose attributes can
change over time is read and triangulated once per sequence.

USD says what may vary: ``UsdAttribute.ValueMightBeTimeVarying()`` is true when an attribute has
more than one time sample, or one sample and a value clip or spline that could add more. It can
report a false "maybe" but never misses variation, so a mesh it calls static is static. Only the
attributes that shape the triangles are asked (points, topology, normals, primvars and their
indices, an implicit prim's size, on the prim and the constant primvars a mesh inherits);
transforms, visibility, materials and instancing are still read every frame by the scene walk.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

from pxr import Usd, UsdGeom

from usdrender.scene.skel import Skeletons
from usdrender.scene.time_varying import own_attributes_vary, varies

if TYPE_CHECKING:
    from usdrender.scene.types import MeshArrays, PrimvarSource



class StaticMeshCache:
    """The arrays of static meshes, keyed by prim path and by what the extraction asked of the
    mesh (the primvars its vertex colour carries, its UV primvar, the primvars it inherits).
    ``stage_key`` names the composed stage the entries belong to (its identity and variant
    selections): another key clears the cache."""

    def __init__(self) -> None:
        self._arrays: dict[tuple, MeshArrays] = {}
        self._static: dict[str, bool] = {}
        self._stage_key: object = None
        self.hits = 0
        self.skeletons = Skeletons()  # skinned meshes' influences and bind poses (scene/skel.py)

    def begin(self, stage_key: object) -> None:
        if stage_key != self._stage_key:
            self._arrays.clear()
            self._static.clear()
            self._stage_key = stage_key
            self.skeletons = Skeletons()

    def is_static(self, gprim: UsdGeom.Gprim | Usd.Prim, inherited: dict | None) -> bool:
        """Whether nothing that shapes the triangles of ``gprim`` (a mesh or an implicit
        prim) can vary: its transform, visibility and purpose are read by the walk each frame
        and do not count."""
        prim = gprim if isinstance(gprim, Usd.Prim) else gprim.GetPrim()
        path = str(prim.GetPath())
        if path not in self._static:
            own = own_attributes_vary(prim)
            above = any(varies(pv.GetAttr()) or varies(pv.GetIndicesAttr())
                        for pv in (inherited or {}).values())
            self._static[path] = not (own or above)
        return self._static[path]

    @staticmethod
    def key(mesh: UsdGeom.Mesh, color: PrimvarSource, uv: str, inherited: dict | None) -> tuple:
        return (str(mesh.GetPath()), color, uv, tuple(sorted(inherited or ())))

    def implicit(self, prim: Usd.Prim, time: Usd.TimeCode, extract) -> MeshArrays | None:
        """An implicit prim's tessellation (``extract(prim, time)``), kept when static; the
        caller gets its own colour array, which it fills in place each frame."""
        if not self.is_static(prim, None):
            return extract(prim, time)
        key = ("implicit", str(prim.GetPath()))
        arrays = self.get(key)
        if arrays is None:
            arrays = extract(prim, time)
            if arrays is not None:
                self.put(key, arrays)
        return None if arrays is None else replace(arrays, colors=arrays.colors.copy())

    def get(self, key: tuple) -> MeshArrays | None:
        arrays = self._arrays.get(key)
        if arrays is not None:
            self.hits += 1
        return arrays

    def put(self, key: tuple, arrays: MeshArrays) -> None:
        self._arrays[key] = arrays

    def __len__(self) -> int:
        return len(self._arrays)
