"""Constant primvars inherited down the namespace, as UsdGeomPrimvarsAPI defines them: a primvar
of constant interpolation authored on an ancestor applies to every descendant that does not
author it itself (a closer one wins). Through instances the ancestors are those of the instance
proxy: the prototype's own prims, then the instance root and its ancestors."""

from __future__ import annotations

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from usdrender.scene.meshes import primvar_values


class InheritedPrimvars:
    """Each ancestor's inheritable set computed once (FindIncrementallyInheritablePrimvars on
    top of its parent's) and shared by all its descendants."""

    def __init__(self, time: Usd.TimeCode):
        self.time = time
        self._sets: dict = {}  # prim path -> {name: UsdGeom.Primvar}
        self._parents: dict = {}  # prim path -> its parent's set

    def of_parent(self, prim: Usd.Prim, path: Sdf.Path | None = None) -> dict:
        """Primvars ``prim`` inherits: its ancestors' constant primvars, nearest first.
        ``path``: the prim's, where the caller has it."""
        path = prim.GetPath() if path is None else path
        found = self._parents.get(path)
        if found is None:
            # siblings share their parent's set: found by its path, not by making its prim
            found = self._sets.get(path.GetParentPath())
            if found is None:
                found = self._of(prim.GetParent())
            self._parents[path] = found
        return found

    def _of(self, prim: Usd.Prim) -> dict:
        path = prim.GetPath()
        found = self._sets.get(path)
        if found is not None:
            return found
        if prim.IsPseudoRoot() or not prim:
            found = {}
        else:
            above = self._of(prim.GetParent())
            added = UsdGeom.PrimvarsAPI(prim).FindIncrementallyInheritablePrimvars(list(above.values()))
            # an empty answer means the prim adds nothing: the parent's set is shared
            found = {pv.GetPrimvarName(): pv for pv in added} if added else above
        self._sets[path] = found
        return found

    def value(self, primvar: UsdGeom.Primvar, width: int) -> tuple[float, ...] | None:
        """The first value of an inherited (constant) primvar, as ``width`` floats."""
        found = primvar_values({"pv": primvar}, "pv", self.time, width)
        if found is None or not len(found[0]):
            return None
        return tuple(float(v) for v in np.asarray(found[0][0]).reshape(-1)[:width])


def own_primvar(prim: Usd.Prim, name: str) -> bool:
    """Whether ``prim`` authors a value for primvar ``name`` itself (then nothing is inherited)."""
    pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar(name)
    return bool(pv) and pv.HasAuthoredValue()
