"""UsdGeomPoints as spheres: one low-poly sphere mesh drawn once per point (an instance each,
scaled by the point's width), so a point set costs one small mesh and one object entry per point
and every pass draws it like any instanced mesh, with G-buffer normals and depth. Per-point
primvars (displayColor, displayOpacity, reader primvars) ride on the per-instance primvar of the
object entry (``Mesh.instance_primvars``)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
from pxr import Usd, UsdGeom

from usdrender import log
from usdrender.scene.meshes import MeshArrays, as_vectors, primvar_values
from usdrender.scene.time_varying import points_at
from usdrender.scene.types import PRIMVAR_A, PRIMVAR_RGB, PrimvarSource

# UsdGeomPoints without widths: Storm's default width, one scene unit
DEFAULT_WIDTH = 1.0
# icosphere subdivisions: 2 gives 320 triangles (silhouette within 1.3 % of the radius); point
# sets larger than LARGE_POINT_SET get 80-triangle spheres (within 5 %)
LARGE_POINT_SET = 50_000


@cache
def icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit-diameter sphere: (V, 3) float64 vertices (also its normals, times 2) and (T, 3)
    counter-clockwise (outward) triangles."""
    t = (1.0 + 5.0 ** 0.5) / 2.0
    verts = np.array([(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
                      (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)], float)
    tris = np.array([(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9),
                     (5, 11, 4), (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2),
                     (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10),
                     (8, 6, 7), (9, 8, 1)])
    verts /= np.linalg.norm(verts, axis=1, keepdims=True)
    for _ in range(subdivisions):
        # split every edge once: midpoints keyed by their sorted vertex pair
        edges = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
        unique, inverse = np.unique(edges, axis=0, return_inverse=True)
        mid = verts[unique].sum(axis=1)
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        m = inverse.reshape(3, -1) + len(verts)  # midpoints of edges 01, 12, 20 per triangle
        a, b, c = tris.T
        tris = np.concatenate([np.stack([a, m[0], m[2]], 1), np.stack([m[0], b, m[1]], 1),
                               np.stack([m[2], m[1], c], 1), np.stack([m[0], m[1], m[2]], 1)])
        verts = np.concatenate([verts, mid])
    return verts * 0.5, tris


@dataclass
class PointSet:
    """A point prim as one sphere mesh and one object-space transform per point."""

    arrays: MeshArrays
    transforms: np.ndarray  # (K, 4, 4) float64, row-vector convention: scale(width) then translate
    primvars: np.ndarray | None  # (K, 4) per-point rgb, a (PrimvarSource), None: none per point
    mask: int  # PRIMVAR_RGB | PRIMVAR_A: channels ``primvars`` holds


def _per_point(authored: dict, name: str | None, time: Usd.TimeCode, width: int, count: int):
    """(values, per point) of a primvar: per point for vertex/varying interpolation, else its
    first value for all points; None when absent or of the wrong length."""
    if not name:
        return None
    found = primvar_values(authored, name, time, width)
    if found is None or not len(found[0]):
        return None
    values, interp = found
    if interp in ("vertex", "varying"):
        return (values, True) if len(values) == count else None
    return values[:1], False


def extract_points(prim: Usd.Prim, time: Usd.TimeCode, source: PrimvarSource,
                   inherited: dict | None = None,
                   velocity_base: Usd.TimeCode | None = None) -> PointSet | None:
    """The sphere mesh and per-point transforms and primvars of a UsdGeomPoints; None (with a
    warning for bad data) when there is nothing to draw. ``inherited``: constant primvars from
    the ancestors, for names the prim does not author; ``velocity_base``: the frame of a scene
    read at a shutter time (time_varying.points_at)."""
    points_schema = UsdGeom.Points(prim)
    points = as_vectors(points_at(points_schema, time, velocity_base), 3)
    if points is None or not len(points):
        return None
    if not np.isfinite(points).all():
        log.warn(f"{prim.GetPath()}: points contain NaN or infinite values; prim skipped", True)
        return None
    count = len(points)
    widths = np.full(count, DEFAULT_WIDTH)
    authored_widths = points_schema.GetWidthsAttr().Get(time)
    if authored_widths is not None and len(authored_widths):
        w = np.asarray(authored_widths, dtype=np.float64).reshape(-1)
        if len(w) == count:
            widths = w
        elif len(w) == 1 or str(points_schema.GetWidthsInterpolation()) == UsdGeom.Tokens.constant:
            widths[:] = w[0]
        else:
            log.warn(f"{prim.GetPath()}: {len(w)} widths for {count} points; width "
                     f"{DEFAULT_WIDTH} used", True)
    verts, tris = icosphere(1 if count > LARGE_POINT_SET else 2)
    n = len(verts)
    authored = {pv.GetPrimvarName(): pv for pv in UsdGeom.PrimvarsAPI(prim).GetPrimvarsWithAuthoredValues()}
    for name, pv in (inherited or {}).items():
        authored.setdefault(name, pv)
    colour = np.array(source.vertex_value(), dtype=np.float32)
    per_point = np.tile(colour, (count, 1))
    mask = 0
    for name, channels, bit in ((source.rgb, slice(0, 3), PRIMVAR_RGB), (source.a, slice(3, 4), PRIMVAR_A)):
        found = _per_point(authored, name, time, channels.stop - channels.start, count)
        if found is None:
            continue
        values, varies = found
        if varies:
            per_point[:, channels] = values
            mask |= bit
        else:
            colour[channels] = values[0]
    transforms = np.zeros((count, 4, 4))
    transforms[:, 0, 0] = transforms[:, 1, 1] = transforms[:, 2, 2] = widths
    transforms[:, 3, :3] = points
    transforms[:, 3, 3] = 1.0
    keep = widths > 0
    arrays = MeshArrays(positions=verts.astype(np.float32), normals=(verts * 2).astype(np.float32),
                        uvs=np.zeros((n, 2), np.float32), colors=np.tile(colour, (n, 1)),
                        indices=tris.astype(np.uint32))
    if not keep.any():
        return None
    return PointSet(arrays, transforms[keep], per_point[keep] if mask else None, mask)
