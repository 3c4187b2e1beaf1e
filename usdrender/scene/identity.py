"""What the ID and Cryptomatte AOVs name: each drawn instance's prim path (the instance proxy's
for native instances), its asset (the nearest ancestor with a ``kind``) and its instance label
(``/World/Trees[12]`` for a PointInstancer's instance 12, ``/World/Chair_3`` for a native
instance). Read during extraction (scene/extract.py); plain data afterwards."""

from __future__ import annotations

import bisect
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

NOT_INSTANCED = -1


@dataclass
class InstanceLabels:
    """Ranges of instance labels: a PointInstancer registers one per instance it draws (by its
    protoIndices index), a native instance one; labels are small integers, looked up lazily so
    a million point instances cost an integer each, not a string. After the walk the ranges are
    renumbered in the order of their paths (``sort_by_path``)."""

    bases: list[int] = field(default_factory=list)
    paths: list[str] = field(default_factory=list)
    indexed: list[bool] = field(default_factory=list)
    keys: list[str] = field(default_factory=list)  # what the ranges are sorted by
    total: int = 0

    def add(self, path: str, count: int, indexed: bool, key: str | None = None) -> int:
        """Register ``count`` labels for ``path``; returns the first. ``key``: the path to sort
        by where ``path`` is inside a prototype (whose name USD may choose otherwise on another
        load): its instance proxy path."""
        base = self.total
        self.bases.append(base)
        self.paths.append(path)
        self.indexed.append(indexed)
        self.keys.append(path if key is None else key)
        self.total += count
        return base

    def sort_by_path(self) -> Callable[[np.ndarray], np.ndarray]:
        """Renumber the ranges in the order of their keys (ties in the walk's order), so that
        an instance's label follows from the paths drawn, not from the order the walk met them
        (the order siblings are authored in, layer strength, prototype grouping). Returns the
        map from the walk's labels to the new ones (-1 stays -1)."""
        old = np.array(self.bases, np.int64)
        counts = np.diff(np.append(old, self.total))
        order = sorted(range(len(old)), key=self.keys.__getitem__)
        new = np.zeros(len(old), np.int64)
        new[order] = np.cumsum(counts[order]) - counts[order]
        offsets = new - old
        self.bases = new[order].tolist()
        self.paths, self.indexed, self.keys = ([column[i] for i in order]
                                               for column in (self.paths, self.indexed, self.keys))

        def relabel(labels: np.ndarray) -> np.ndarray:
            if not len(old):
                return labels
            # the last range starting at or before a label holds it (an empty one shares its base)
            ranges = np.maximum(np.searchsorted(old, labels, side="right") - 1, 0)
            return np.where(labels < 0, labels, labels + offsets[ranges])

        return relabel

    def name(self, label: int) -> str:
        """``path[index]`` for an instancer's instance, ``path`` for a native instance."""
        i = bisect.bisect_right(self.bases, label) - 1
        if i < 0 or label >= self.total:
            raise KeyError(label)
        return f"{self.paths[i]}[{label - self.bases[i]}]" if self.indexed[i] else self.paths[i]


def proxy_path(path: str, chain: tuple) -> str:
    """The instance proxy path of a prototype prim's ``path`` through ``chain`` ((prototype
    path, instance path) pairs, outermost first), as ``_Walker.proxy_prim`` resolves it."""
    for proto, instance in reversed(chain):
        proto, instance = str(proto), str(instance)
        if path == proto or path.startswith(proto + "/"):
            path = instance + path[len(proto):]
    return path


class AssetLookup:
    """The CryptoAsset name of a prim: its nearest ancestor (itself included) with an authored
    ``kind`` (a model: component, assembly, group, or a subcomponent), else the prim itself;
    ancestors asked once per stage walk."""

    def __init__(self, stage):
        self.stage = stage
        self._kind: dict[str, bool] = {}

    def has_kind(self, path: str, prim=None) -> bool:
        """``prim``: the one at ``path``, where the caller has it."""
        found = self._kind.get(path)
        if found is None:
            prim = self.stage.GetPrimAtPath(path) if prim is None else prim
            # the metadata itself: UsdModelAPI.GetKind costs 5 x as much, per mesh
            found = bool(prim) and prim.HasAuthoredMetadata("kind") and bool(prim.GetMetadata("kind"))
            self._kind[path] = found
        return found

    def asset(self, path: str, prim=None) -> str:
        """``prim``: the one at ``path``, where the caller has it (not for a proxy path)."""
        if prim is not None and self.has_kind(path, prim):
            return path
        current = path if prim is None else path.rsplit("/", 1)[0]
        while current and current != "/":
            if self.has_kind(current):
                return current
            current = current.rsplit("/", 1)[0]
        return path


def instance_names(mesh_path: str, chains: list[tuple], rows: np.ndarray, assets: AssetLookup,
                   prim=None) -> tuple[tuple[tuple[str, str], ...], np.ndarray]:
    """Per distinct instance chain of a mesh's rows: (prim path, asset path); and each row's
    index into them. ``prim``: the mesh's (spares finding it again where it is its own path)."""
    if rows.size == 1:  # a mesh drawn once (most): np.unique costs more than the rest here
        chain = chains[int(rows.reshape(-1)[0])]
        path = proxy_path(mesh_path, chain)
        return ((path, assets.asset(path, None if chain else prim)),), np.zeros(1, np.int32)
    unique, index = np.unique(rows, return_inverse=True)
    names = []
    for chain in unique:
        path = proxy_path(mesh_path, chains[int(chain)])
        names.append((path, assets.asset(path)))
    return tuple(names), index.reshape(-1).astype(np.int32)
