"""Tessellation of the implicit UsdGeom prims: Sphere, Cube, Cylinder, Cone, Capsule, Plane.

Round shapes are surfaces of revolution around the prim's axis, built from a profile of
(radius, height) points with their normals; 96 segments around keep silhouettes smooth at
1080p. Every shape is made around +Z and turned to its ``axis`` by a cyclic permutation
(a proper rotation, so winding and normals stay outward)."""

from __future__ import annotations

import numpy as np
from pxr import Usd, UsdGeom

from usdrender.scene.meshes import MeshArrays, primvar_values
from usdrender.scene.types import PrimvarSource
from usdrender.scene.validate import positive_size

SEGMENTS = 96
RINGS = 48  # per half circle of latitude


def _revolve(r: np.ndarray, z: np.ndarray, nr: np.ndarray, nz: np.ndarray, v: np.ndarray,
             segments: int = SEGMENTS):
    """Grid of profile x angle; returns positions, normals, uvs, triangles."""
    phi = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    c, s = np.cos(phi)[None, :], np.sin(phi)[None, :]
    R, Z = r[:, None], z[:, None]
    pos = np.stack([R * c, R * s, np.broadcast_to(Z, (len(r), segments + 1))], -1)
    nrm = np.stack([nr[:, None] * c, nr[:, None] * s,
                    np.broadcast_to(nz[:, None], (len(r), segments + 1))], -1)
    uv = np.stack(np.broadcast_arrays(phi[None, :] / (2 * np.pi), v[:, None]), -1)
    rows, cols = np.meshgrid(np.arange(len(r) - 1), np.arange(segments), indexing="ij")
    a = (rows * (segments + 1) + cols).reshape(-1)
    b, cc, d = a + segments + 1, a + 1, a + segments + 2
    tris = np.concatenate([np.stack([a, b, cc], 1), np.stack([cc, b, d], 1)])
    return pos.reshape(-1, 3), nrm.reshape(-1, 3), uv.reshape(-1, 2), tris


def _combine(parts) -> MeshArrays:
    positions, normals, uvs, tris, base = [], [], [], [], 0
    for p, n, uv, t in parts:
        positions.append(p)
        normals.append(n)
        uvs.append(uv)
        tris.append(t + base)
        base += len(p)
    p, n, uv, t = (np.concatenate(x) for x in (positions, normals, uvs, tris))
    # drop the degenerate triangles at poles and disc centres, then face every triangle outward
    p0, p1, p2 = p[t[:, 0]], p[t[:, 1]], p[t[:, 2]]
    geo = np.cross(p1 - p0, p2 - p0)
    keep = np.linalg.norm(geo, axis=1) > 1e-12 * max(1.0, float(np.abs(p).max()) ** 2)
    t, geo = t[keep], geo[keep]
    flip = np.einsum("ij,ij->i", geo, n[t].sum(axis=1)) < 0
    t[flip] = t[flip][:, [0, 2, 1]]
    return MeshArrays(
        positions=np.ascontiguousarray(p, dtype=np.float32),
        normals=np.ascontiguousarray(n, dtype=np.float32),
        uvs=np.ascontiguousarray(uv, dtype=np.float32),
        colors=np.ones((len(p), 4), dtype=np.float32),
        indices=np.ascontiguousarray(t, dtype=np.uint32),
    )


def _disc(radius: float, z: float, facing: float):
    return _revolve(np.array([0.0, radius]), np.array([z, z]), np.zeros(2), np.full(2, facing),
                    np.array([0.0, 1.0]))


def _arc(radius: float, center_z: float, t0: float, t1: float, rings: int, v0: float, v1: float,
         segments: int = SEGMENTS):
    """Part of a sphere: polar angle t from +Z (0) to -Z (pi)."""
    t = np.linspace(t0, t1, rings + 1)
    return _revolve(radius * np.sin(t), center_z + radius * np.cos(t), np.sin(t), np.cos(t),
                    np.linspace(v1, v0, rings + 1), segments)


def sphere(radius: float, segments: int = SEGMENTS) -> MeshArrays:
    return _combine([_arc(radius, 0.0, 0.0, np.pi, segments // 2, 0.0, 1.0, segments)])


def cylinder(radius: float, height: float) -> MeshArrays:
    h = height / 2.0
    side = _revolve(np.array([radius, radius]), np.array([-h, h]), np.ones(2), np.zeros(2),
                    np.array([0.0, 1.0]))
    return _combine([side, _disc(radius, h, 1.0), _disc(radius, -h, -1.0)])


def cone(radius: float, height: float) -> MeshArrays:
    h = height / 2.0
    slope = np.hypot(radius, height)
    nr, nz = height / slope, radius / slope
    side = _revolve(np.array([radius, 0.0]), np.array([-h, h]), np.full(2, nr), np.full(2, nz),
                    np.array([0.0, 1.0]))
    return _combine([side, _disc(radius, -h, -1.0)])


def capsule(radius: float, height: float) -> MeshArrays:
    h = height / 2.0
    side = _revolve(np.array([radius, radius]), np.array([-h, h]), np.ones(2), np.zeros(2),
                    np.array([0.25, 0.75]))
    top = _arc(radius, h, 0.0, np.pi / 2, RINGS // 2, 0.75, 1.0)
    bottom = _arc(radius, -h, np.pi / 2, np.pi, RINGS // 2, 0.0, 0.25)
    return _combine([top, side, bottom])


def cube(size: float) -> MeshArrays:
    h = size / 2.0
    parts = []
    for axis in range(3):
        for sign in (1.0, -1.0):
            n = np.zeros(3)
            n[axis] = sign
            u = np.zeros(3)
            u[(axis + 1) % 3] = 1.0
            v = np.cross(n, u)
            corners = np.array([(-1, -1), (1, -1), (1, 1), (-1, 1)], float)
            p = (n + corners[:, :1] * u + corners[:, 1:] * v) * h
            parts.append((p, np.tile(n, (4, 1)), (corners + 1) / 2, np.array([[0, 1, 2], [0, 2, 3]])))
    return _combine(parts)


def plane(width: float, length: float) -> MeshArrays:
    w, ln = width / 2.0, length / 2.0
    p = np.array([(-w, -ln, 0), (w, -ln, 0), (w, ln, 0), (-w, ln, 0)], float)
    uv = np.array([(0, 0), (1, 0), (1, 1), (0, 1)], float)
    return _combine([(p, np.tile([0.0, 0.0, 1.0], (4, 1)), uv, np.array([[0, 1, 2], [0, 2, 3]]))])


# cyclic permutations taking the canonical +Z axis to the prim's axis
_AXIS_ORDER = {"X": [2, 0, 1], "Y": [1, 2, 0], "Z": [0, 1, 2]}


def _to_axis(arrays: MeshArrays, axis: str) -> MeshArrays:
    order = _AXIS_ORDER.get(str(axis), _AXIS_ORDER["Z"])
    arrays.positions = np.ascontiguousarray(arrays.positions[:, order])
    arrays.normals = np.ascontiguousarray(arrays.normals[:, order])
    return arrays


IMPLICIT_TYPES = (UsdGeom.Sphere, UsdGeom.Cube, UsdGeom.Cylinder, UsdGeom.Cone, UsdGeom.Capsule,
                  UsdGeom.Plane)


def extract_implicit(prim: Usd.Prim, time: Usd.TimeCode) -> MeshArrays | None:
    def get(schema, name):
        return float(getattr(schema, f"Get{name}Attr")().Get(time))

    def sizes(schema, *names):
        """The dimensions, or None (warned) when one is not a positive finite number."""
        values = [get(schema, name) for name in names]
        ok = all([positive_size(str(prim.GetPath()), name[0].lower() + name[1:], v, name == "Height")
                  for name, v in zip(names, values, strict=True)])
        return values if ok else None

    if prim.IsA(UsdGeom.Sphere):
        dims = sizes(UsdGeom.Sphere(prim), "Radius")
        return sphere(*dims) if dims else None
    if prim.IsA(UsdGeom.Cube):
        dims = sizes(UsdGeom.Cube(prim), "Size")
        return cube(*dims) if dims else None
    for kind, build in ((UsdGeom.Cylinder, cylinder), (UsdGeom.Cone, cone), (UsdGeom.Capsule, capsule)):
        if prim.IsA(kind):
            schema = kind(prim)
            dims = sizes(schema, "Radius", "Height")
            return _to_axis(build(*dims), schema.GetAxisAttr().Get(time)) if dims else None
    if prim.IsA(UsdGeom.Plane):
        schema = UsdGeom.Plane(prim)
        dims = sizes(schema, "Width", "Length")
        return _to_axis(plane(*dims), schema.GetAxisAttr().Get(time)) if dims else None
    return None


def primvar_color(prim: Usd.Prim, time: Usd.TimeCode, source: PrimvarSource,
                  inherited: dict | None = None) -> np.ndarray:
    """The vertex colour (rgb, a) of an implicit prim: the first value of each primvar the
    source names (implicit prims are drawn in one colour), its own or ``inherited`` from its
    ancestors, else the readers' fallbacks."""
    out = np.array(source.vertex_value(), dtype=np.float32)
    for name, channels in ((source.rgb, slice(0, 3)), (source.a, slice(3, 4))):
        pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar(name) if name else None
        if not (pv and pv.HasAuthoredValue()):
            pv = (inherited or {}).get(name)
        if not pv:
            continue
        found = primvar_values({name: pv}, name, time, channels.stop - channels.start)
        if found is not None and len(found[0]):
            out[channels] = found[0][0]
    return out
