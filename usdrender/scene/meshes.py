"""UsdGeomMesh to triangles: fan triangulation, primvar flattening and smooth normals, vectorized."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, replace
from functools import partial
from itertools import repeat

import numpy as np
from pxr import Usd, UsdGeom

from usdrender import log
from usdrender.scene import subdivision
from usdrender.scene.mesh_cache import StaticMeshCache
from usdrender.scene.skel import Pose
from usdrender.scene.time_varying import moves_by_velocity, points_at
from usdrender.scene.types import FALLBACK_DISPLAY_COLOR, MeshArrays, PrimvarSource


@dataclass
class Topology:
    """Triangulation of a polygon mesh in terms of its face-vertex corners."""

    fan_corner_tris: np.ndarray | None  # (T, 3) index into faceVertexIndices; None: uniform
    counts: np.ndarray  # (F,) faceVertexCounts
    face_vertex_indices: np.ndarray  # (C,) point index of every corner
    uniform_fan: np.ndarray | None = None  # (n - 2, 3) corners of each face's fan, all faces n-gons

    @property
    def corner_tris(self) -> np.ndarray:
        """(T, 3) index into faceVertexIndices of every triangle's corners."""
        if self.fan_corner_tris is not None:
            return self.fan_corner_tris
        n = self.face_vertex_indices.size // max(self.counts.size, 1)
        return (np.arange(self.counts.size)[:, None, None] * n + self.uniform_fan[None]).reshape(-1, 3)

    @property
    def face_of_corner(self) -> np.ndarray:
        """(C,) face id of every corner (only per-corner primvars need it)."""
        return np.repeat(np.arange(self.counts.size), self.counts)

    def corner_columns(self) -> list[np.ndarray]:
        """The point indices of the triangles' first, second and third corners: three
        contiguous (T,) arrays, the columns of point_tris()."""
        if self.uniform_fan is not None:
            # one gather per corner along the faces' rows: (F, n - 2), contiguous, in
            # point_tris' order (face by face, fan triangle by fan triangle)
            faces = self.face_vertex_indices.reshape(self.counts.size, -1)
            return [np.take(faces, self.uniform_fan[:, c], axis=1).reshape(-1) for c in range(3)]
        corner_tris = self.corner_tris
        return [np.take(self.face_vertex_indices, corner_tris[:, c]) for c in range(3)]

    def point_tris(self) -> np.ndarray:
        """(T, 3) point indices of the triangles."""
        if self.uniform_fan is not None:
            # one gather of the corners instead of building corner_tris and then taking
            faces = self.face_vertex_indices.reshape(self.counts.size, -1)
            return faces[:, self.uniform_fan].reshape(-1, 3)
        return np.take(self.face_vertex_indices, self.corner_tris)


def triangulate(counts: np.ndarray, indices: np.ndarray, left_handed: bool) -> Topology:
    """Fan-triangulate faces of any size (faces with fewer than 3 corners are dropped)."""
    counts = np.asarray(counts, dtype=np.int64)
    indices = np.asarray(indices)
    # USD's int32 as it is (half the memory of a widened copy: a first read pays per page)
    indices = indices if indices.dtype == np.int32 else np.asarray(indices, dtype=np.int64)
    if counts.size and counts.min() == counts.max() and counts[0] >= 3:
        return _triangulate_uniform(int(counts[0]), counts, indices, left_handed)
    starts = np.cumsum(counts) - counts
    ntri = np.maximum(counts - 2, 0)
    tri_face = np.repeat(np.arange(counts.size), ntri)
    # k runs 1..count-2 inside each face
    first_tri = np.cumsum(ntri) - ntri
    k = np.arange(tri_face.size) - np.repeat(first_tri, ntri) + 1
    base = starts[tri_face]
    second, third = base + k, base + k + 1
    if left_handed:
        second, third = third, second
    corner_tris = np.stack([base, second, third], axis=1)
    return Topology(corner_tris, counts, indices)


def _triangulate_uniform(n: int, counts: np.ndarray, indices: np.ndarray, left_handed: bool) -> Topology:
    """The common all-triangles / all-quads case without the per-face bookkeeping."""
    k = np.arange(1, n - 1)
    fan = np.stack([np.zeros_like(k), k + 1, k] if left_handed else [np.zeros_like(k), k, k + 1], 1)
    return Topology(None, counts, indices, fan)


def _columns(rows: np.ndarray) -> list[np.ndarray]:
    return [rows[:, c] for c in range(3)]


def face_normals(points: np.ndarray, point_tris: np.ndarray) -> np.ndarray:
    """Unnormalized triangle normals, (T, 3); their length is twice the triangle's area."""
    return np.stack(_face_normal_columns(points, _columns(point_tris)), axis=1)


def _face_normal_columns(points: np.ndarray, corners: list[np.ndarray]) -> list[np.ndarray]:
    """The x, y and z of each triangle's unnormalized normal from its corners' point indices,
    each a contiguous (T,) array (by components: np.cross is several times slower on (N, 3)
    arrays, and strided columns cost a copy or a slow loop)."""
    with np.errstate(over="ignore", invalid="ignore"):  # points near the float limit overflow
        e1, e2 = [], []
        for a in range(3):
            # one axis of the points at a time: each freed block is the next one's (a first
            # read pays a page fault per new page)
            axis = np.ascontiguousarray(points[:, a])
            p0 = np.take(axis, corners[0])
            edge = np.take(axis, corners[1])
            edge -= p0
            e1.append(edge)
            edge = np.take(axis, corners[2])
            edge -= p0
            e2.append(edge)
            del axis, p0
        x = e1[1] * e2[2]
        x -= e1[2] * e2[1]
        y = e1[2] * e2[0]
        y -= e1[0] * e2[2]
        z = e1[0] * e2[1]
        z -= e1[1] * e2[0]
    return [x, y, z]


def _zero_area_columns(face_n: list[np.ndarray]) -> np.ndarray:
    """Triangles whose normal (by components) has a squared length of 0 (underflowed too: no
    direction to give). A sum of squares is 0 exactly when each square is, so the order of the
    sum cannot matter; by columns it is several times faster than np.einsum in float32."""
    x, y, z = face_n
    squared = x * x
    squared += y * y
    squared += z * z
    return squared == 0.0


def _smooth_normals_by_columns(n: int, corners: list[np.ndarray],
                               face_n: list[np.ndarray]) -> np.ndarray:
    """Area-weighted normals of ``n`` points from the triangles' corner columns and their face
    normals' components."""
    corners = [np.ascontiguousarray(c, dtype=np.intp) for c in corners]  # bincount's index type
    normals = np.empty((n, 3), dtype=np.float64)
    for axis in range(3):
        # one bincount per corner column: no repeated weights array; one axis's weights at a
        # time (the three at once were as large as the normals)
        weights = np.ascontiguousarray(face_n[axis], dtype=np.float64)
        normals[:, axis] = sum(np.bincount(c, weights=weights, minlength=n) for c in corners)
    return _normalize(normals, in_place=True)


def _zero_area(face_n: np.ndarray) -> np.ndarray:
    """_zero_area_columns of (T, 3) face normals."""
    return _zero_area_columns(_columns(face_n))


def smooth_point_normals(points: np.ndarray, point_tris: np.ndarray,
                         face_n: np.ndarray | None = None) -> np.ndarray:
    """Area-weighted vertex normals."""
    corners = _columns(point_tris)
    columns = _face_normal_columns(points, corners) if face_n is None else _columns(face_n)
    return _smooth_normals_by_columns(points.shape[0], corners, columns)


def _normalize(v: np.ndarray, in_place: bool = False) -> np.ndarray:
    """``v``'s rows at unit length (in ``v`` itself where ``in_place``: a temporary's)."""
    with np.errstate(over="ignore", invalid="ignore"):
        length = np.sqrt(np.einsum("ij,ij->i", v, v))
        out = np.divide(v, np.maximum(length, 1e-30)[:, None], out=v if in_place else None)
    # zero, and overflowed (points near the float limit), normals point up; a finite length
    # above zero means finite components, so the length alone is checked
    bad = ~((length > 1e-20) & (length < np.inf))
    if bad.any():
        out[bad] = (0.0, 0.0, 1.0)
    return out


def primvar_values(authored: dict, name: str, time: Usd.TimeCode, width: int):
    """Flattened primvar values and interpolation, or None when not authored."""
    pv = authored.get(name)
    if pv is None:
        return None
    value = pv.ComputeFlattened(time)
    if not pv.GetTypeName().isArray and value is not None:
        value = np.atleast_1d(np.asarray(value, dtype=np.float64))[None]  # one constant value
    values = as_vectors(value, width)
    if values is None:
        return None
    return values, str(pv.GetInterpolation())


def as_vectors(value, width: int) -> np.ndarray | None:
    """A (N, width) float64 array from a Vt array, or None when the value has another shape."""
    if value is None:
        return None
    try:
        arr = np.asarray(value)
        if arr.dtype.kind not in "fiu" or arr.dtype == np.float16:
            arr = arr.astype(np.float64)
    except (TypeError, ValueError):
        return None
    if arr.ndim == 1 and width == 1:  # float[] primvars
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[1] < width:
        return None
    return arr[:, :width]


def _expected_length(interp: str, n_points: int, n_faces: int, n_corners: int) -> int:
    return {"constant": 1, "uniform": n_faces, "vertex": n_points, "varying": n_points,
            "faceVarying": n_corners}.get(interp, -1)


@dataclass
class _Raw:
    """One mesh as read from USD and checked, before triangulation."""

    path: str
    points: np.ndarray
    counts: np.ndarray
    indices: np.ndarray
    left: bool
    attrs: dict
    color_fallback: tuple[float, float, float, float]  # vertex colour where its primvars are missing
    subdivided: bool = False
    tags: subdivision.SubdivTags | None = None  # set where the mesh is refined or has holes
    level: int = 0  # refinement steps
    face_parent: np.ndarray | None = None  # authored face of each face, once refined

    @property
    def per_corner(self) -> bool:
        return any(interp in ("faceVarying", "uniform") for _, interp in self.attrs.values())


def _read(mesh: UsdGeom.Mesh | Usd.Prim, time: Usd.TimeCode, color: PrimvarSource,
          uv_primvar: str, authored_names=None, inherited: dict | None = None, level: int = 0,
          velocity_base: Usd.TimeCode | None = None) -> _Raw | None:
    """``mesh``: a UsdGeomMesh or its prim;
    ``authored_names``: the prim's GetAuthoredPropertyNames() where the caller has them;
    ``inherited``: constant primvars from its ancestors, read where the mesh lacks them;
    ``level``: refinement steps for a subdivision surface (0: its control cage);
    ``velocity_base``: the frame of a scene read at a shutter time (time_varying.points_at)."""
    # the prim's own attributes, not the schema's getters: each getter makes an object, and a
    # stage of many small meshes pays for every call (the schema only where a rare case needs it)
    prim = mesh if isinstance(mesh, Usd.Prim) else mesh.GetPrim()
    path = prim.GetPath()
    if velocity_base is None:
        points = prim.GetAttribute("points").Get(time)
    else:
        mesh = UsdGeom.Mesh(prim)
        points = points_at(mesh, time, velocity_base)
    counts = prim.GetAttribute("faceVertexCounts").Get(time)
    indices = prim.GetAttribute("faceVertexIndices").Get(time)
    if points is None or counts is None or indices is None:
        return None
    points = as_vectors(points, 3)
    if points is None:
        log.warn(f"{path}: points value is not an array of 3-vectors; mesh skipped", True)
        return None
    # int32 views of USD's arrays: widened later, on the worker threads (see start_meshes)
    counts = np.asarray(counts)
    indices = np.asarray(indices)
    if len(points) == 0 or counts.size == 0 or indices.size == 0:
        return None
    # NaN points and indices that do not fit are found by _problems(), for many meshes at once
    n_points, n_faces, n_corners = len(points), counts.size, indices.size
    # one call for what is authored: the schema's fallbacks for the rest, without a Get each
    # (these calls are most of the per-mesh time in scenes of many small meshes)
    names = set(prim.GetAuthoredPropertyNames() if authored_names is None else authored_names)
    left = "orientation" in names and \
        prim.GetAttribute("orientation").Get(time) == UsdGeom.Tokens.leftHanded

    attrs: dict[str, tuple[np.ndarray, str]] = {}
    # subdivision surfaces ignore authored normals (UsdGeomMesh); their cage gets smooth ones;
    # unauthored, the scheme is the schema's fallback, catmullClark
    scheme = str(prim.GetAttribute("subdivisionScheme").Get(time)) if "subdivisionScheme" in names \
        else "catmullClark"
    subdivided = scheme != UsdGeom.Tokens.none
    has_primvars = any(map(str.startswith, names, repeat("primvars:")))
    authored = {pv.GetPrimvarName(): pv
                for pv in UsdGeom.PrimvarsAPI(prim).GetPrimvarsWithAuthoredValues()
                } if has_primvars else {}
    for name, pv in (inherited or {}).items():
        authored.setdefault(name, pv)
    if authored or "normals" in names:  # else no primvar or normals to look for
        if not isinstance(mesh, UsdGeom.Mesh):
            mesh = UsdGeom.Mesh(prim)
        _read_primvars(mesh, time, color, uv_primvar, names, authored, subdivided, attrs,
                       (n_points, n_faces, n_corners))
    # a bilinear surface is its polygons: drawn as they are, not a cage of something smoother
    raw = _Raw(path.pathString, points, counts, indices, left, attrs, color.vertex_value(),
               subdivided and scheme != "bilinear")
    if (subdivided and level > 0) or "holeIndices" in names:
        raw.tags = _subdivision_tags(UsdGeom.Mesh(prim), time, names)
        raw.level = level if subdivided else 0
    return raw


def _read_primvars(mesh: UsdGeom.Mesh, time: Usd.TimeCode, color: PrimvarSource, uv_primvar: str,
                   names: set, authored: dict, subdivided: bool, attrs: dict,
                   sizes: tuple[int, int, int]) -> None:
    """The mesh's normals, uvs and vertex colour primvars into ``attrs`` (key -> (values,
    interpolation)), each checked against the mesh's ``sizes`` (points, faces, corners):
    one of the wrong length or with non-finite values is warned about and ignored."""
    path = mesh.GetPath()
    n_points, n_faces, n_corners = sizes
    uv_names = tuple(dict.fromkeys((uv_primvar, "st", "st0", "UVMap")))
    width = {"uvs": 2, "alpha": 1}
    for key, candidates in (("normals", ("normals",)), ("uvs", uv_names),
                            ("colors", (color.rgb,) if color.rgb else ()),
                            ("alpha", (color.a,) if color.a else ())):
        if key == "normals" and subdivided:
            _check_ignored_normals(mesh, time, names, authored, n_points, n_faces, n_corners)
            continue
        for name in candidates:
            found = primvar_values(authored, name, time, width.get(key, 3))
            if found is None and key == "normals" and "normals" in names:
                raw = as_vectors(mesh.GetNormalsAttr().Get(time), 3)
                if raw is not None and len(raw):
                    found = (raw, str(mesh.GetNormalsInterpolation()))
            if found is None:
                continue
            values, interp = found
            if values.shape[0] != _expected_length(interp, n_points, n_faces, n_corners):
                log.warn(f"{path}: primvar {name} has {values.shape[0]} values for "
                         f"'{interp}' interpolation; ignored", True)
                continue
            if not np.isfinite(values).all():
                log.warn(f"{path}: primvar {name} has NaN or infinite values; ignored", True)
                continue
            attrs[key] = found
            break


def _check_ignored_normals(mesh: UsdGeom.Mesh, time: Usd.TimeCode, names: set, authored: dict,
                           n_points: int, n_faces: int, n_corners: int) -> None:
    """A subdivision surface's authored normals are ignored (UsdGeomMesh), but a count that
    fits no interpolation is still a broken stage: said, as for any mesh."""
    if "normals" in authored:  # primvars:normals
        found = primvar_values(authored, "normals", time, 3)
    elif "normals" in names:
        raw = as_vectors(mesh.GetNormalsAttr().Get(time), 3)
        found = (raw, str(mesh.GetNormalsInterpolation())) if raw is not None and len(raw) else None
    else:
        return
    if found is not None and found[0].shape[0] != _expected_length(found[1], n_points, n_faces,
                                                                   n_corners):
        log.warn(f"{mesh.GetPath()}: primvar normals has {found[0].shape[0]} values for "
                 f"'{found[1]}' interpolation; ignored", True)


def _subdivision_tags(mesh: UsdGeom.Mesh, time: Usd.TimeCode, names: set) -> subdivision.SubdivTags:
    """The mesh's authored scheme, boundary rule, creases, corners and holes."""
    def ints(attr) -> np.ndarray:
        value = attr.Get(time) if attr.GetName() in names else None
        return np.zeros(0, np.int64) if value is None else np.asarray(value, np.int64).reshape(-1)

    def floats(attr) -> np.ndarray:
        value = attr.Get(time) if attr.GetName() in names else None
        return np.zeros(0) if value is None else np.asarray(value, np.float64).reshape(-1)

    def token(attr, fallback: str) -> str:
        return str(attr.Get(time)) if attr.GetName() in names else fallback

    return subdivision.SubdivTags(
        scheme=token(mesh.GetSubdivisionSchemeAttr(), "catmullClark"),
        boundary=token(mesh.GetInterpolateBoundaryAttr(), "edgeAndCorner"),
        crease_indices=ints(mesh.GetCreaseIndicesAttr()),
        crease_lengths=ints(mesh.GetCreaseLengthsAttr()),
        crease_sharpness=floats(mesh.GetCreaseSharpnessesAttr()),
        corner_indices=ints(mesh.GetCornerIndicesAttr()),
        corner_sharpness=floats(mesh.GetCornerSharpnessesAttr()),
        holes=ints(mesh.GetHoleIndicesAttr()))


def _refined(raw: _Raw) -> _Raw:
    """``raw`` refined ``raw.level`` times by its scheme, without its hole faces; its
    primvars refined with it (vertex by the scheme's weights, varying and faceVarying
    linearly, uniform from the face each face comes from)."""
    tags, level = raw.tags, raw.level
    if level and tags.scheme == "loop" and (raw.counts != 3).any():
        log.warn(f"{raw.path}: loop subdivision needs triangles; drawn as its control cage", True)
        level = 0
    if level and raw.counts.min() < 3:
        log.warn(f"{raw.path}: faces of fewer than 3 points; drawn as its control cage", True)
        level = 0
    if tags.scheme not in ("catmullClark", "loop"):
        level = 0  # bilinear refinement does not change the surface
    by_interp: dict[str, list[str]] = {}
    for key, (_, interp) in raw.attrs.items():
        by_interp.setdefault(interp, []).append(key)

    def stacked(interp: str, first: np.ndarray | None = None) -> np.ndarray | None:
        parts = ([first] if first is not None else []) + \
            [raw.attrs[k][0].astype(np.float64) for k in by_interp.get(interp, [])]
        return np.concatenate(parts, axis=1) if parts else None

    mesh = subdivision.prepare(raw.counts, raw.indices, stacked("vertex", raw.points), tags,
                               stacked("varying"), stacked("faceVarying"))
    mesh = subdivision.drawn(subdivision.refine(mesh, tags.scheme, level))
    attrs = dict(raw.attrs)

    def split(interp: str, values: np.ndarray | None, column: int = 0) -> None:
        for key in by_interp.get(interp, []):
            width = raw.attrs[key][0].shape[1]
            attrs[key] = (values[:, column:column + width], interp)
            column += width

    split("vertex", mesh.vertex, 3)
    split("varying", mesh.varying)
    split("faceVarying", mesh.face_varying)
    for key in by_interp.get("uniform", []):
        attrs[key] = (raw.attrs[key][0][mesh.parent_face], "uniform")
    return _Raw(raw.path, mesh.vertex[:, :3], mesh.counts, mesh.indices, raw.left, attrs,
                raw.color_fallback, raw.subdivided and level == 0, face_parent=mesh.parent_face)


def _fill_attributes(raw: _Raw, gather, uvs: np.ndarray, colors: np.ndarray) -> None:
    """Write the mesh's authored uvs and vertex colour (rgb and a from two primvars of any
    interpolations) over ``uvs`` and ``colors``, which hold the defaults."""
    if "uvs" in raw.attrs:
        uvs[:] = gather(*raw.attrs["uvs"])[:, :2]
    if "colors" in raw.attrs:
        colors[:, :3] = gather(*raw.attrs["colors"])[:, :3]
    if "alpha" in raw.attrs:
        colors[:, 3] = gather(*raw.attrs["alpha"])[:, 0]


def _vertex_attributes(raw: _Raw, n_vertices: int, gather) -> tuple[np.ndarray, np.ndarray]:
    uvs = np.zeros((n_vertices, 2), dtype=np.float32)
    colors = np.empty((n_vertices, 4), dtype=np.float32)
    colors[:] = raw.color_fallback  # the readers' fallbacks where a primvar is missing
    _fill_attributes(raw, gather, uvs, colors)
    return uvs, colors


def _arrays(positions, normals, uvs, colors, tris, tri_face) -> MeshArrays:
    return MeshArrays(
        positions=np.ascontiguousarray(positions, dtype=np.float32),
        normals=np.ascontiguousarray(normals, dtype=np.float32),
        uvs=np.ascontiguousarray(uvs, dtype=np.float32),
        colors=np.ascontiguousarray(colors, dtype=np.float32),
        indices=np.ascontiguousarray(tris, dtype=np.uint32),
        tri_face=tri_face,
    )


def _single(raw: _Raw) -> MeshArrays | None:
    """Triangles and per-vertex attributes of one mesh of any primvar interpolation."""
    topo = triangulate(raw.counts, raw.indices, raw.left)
    points, attrs = raw.points, raw.attrs
    if raw.per_corner:
        # one vertex per face corner; triangles index corners directly
        vertex_point = topo.face_vertex_indices
        tris = topo.corner_tris
    else:
        vertex_point = None  # vertices are the points themselves
        tris = np.take(topo.face_vertex_indices, topo.corner_tris)
    n_vertices = len(points) if vertex_point is None else vertex_point.size

    def gather(values: np.ndarray, interp: str) -> np.ndarray:
        if interp == "constant":
            return np.repeat(values[:1], n_vertices, axis=0)
        if interp in ("vertex", "varying"):
            return values if vertex_point is None else values[vertex_point]
        if interp == "uniform":
            return values[topo.face_of_corner]
        return values  # faceVarying, already per corner

    # zero-area triangles draw nothing and would give NaN normals: drop them
    point_tris = tris if vertex_point is None else np.take(topo.face_vertex_indices, topo.corner_tris)
    face_n = face_normals(points, point_tris)
    degenerate = _zero_area(face_n)
    tri_face = np.repeat(np.arange(raw.counts.size), np.maximum(raw.counts - 2, 0))
    if degenerate.any():
        log.warn(f"{raw.path}: {int(degenerate.sum())} zero-area triangle(s) dropped", True)
        keep = ~degenerate
        tris, tri_face, point_tris, face_n = tris[keep], tri_face[keep], point_tris[keep], face_n[keep]
        if tris.size == 0:
            return None
    positions = points if vertex_point is None else points[vertex_point]
    if "normals" in attrs:
        normals = _normalize(gather(*attrs["normals"]).astype(np.float64))
    else:
        normals = smooth_point_normals(points, point_tris, face_n)
        if vertex_point is not None:
            normals = normals[vertex_point]
    uvs, colors = _vertex_attributes(raw, n_vertices, gather)
    arrays = _arrays(positions, normals, uvs, colors, tris, tri_face)
    arrays.subdivided = raw.subdivided
    return arrays


def _batch(raws: list[_Raw]) -> list[MeshArrays | None]:
    """Many meshes whose primvars are all per point, triangulated and given normals together:
    one set of numpy calls for the lot instead of one per mesh (scenes of many small meshes
    spend most of their time in per-call overhead otherwise)."""
    n_points = np.array([len(r.points) for r in raws])
    point_start = np.concatenate([[0], np.cumsum(n_points)])
    n_faces = np.array([r.counts.size for r in raws])
    face_start = np.concatenate([[0], np.cumsum(n_faces)])
    points, counts, indices = _end_to_end(raws, point_start[:-1])
    points = points.astype(np.float32, copy=False)
    topo = triangulate(counts, indices, False)
    del indices
    tris_per_face = np.maximum(counts - 2, 0)
    tri_face = np.repeat(np.arange(counts.size), tris_per_face)
    # each triangle's mesh: a repeat, not a search per triangle; none for one large mesh
    single = len(raws) == 1
    tri_mesh = None if single else np.repeat(
        np.arange(len(raws)), np.diff(np.concatenate([[0], np.cumsum(tris_per_face)])[face_start]))
    left = np.array([r.left for r in raws])
    # the triangles' corners as three contiguous columns, not (T, 3) rows: gathers, products
    # and bincounts then run on contiguous arrays (strided columns cost a copy or a slow loop)
    corners = topo.corner_columns()
    if left.any():
        flip = True if single else left[tri_mesh]
        corners[1], corners[2] = np.where(flip, corners[2], corners[1]), \
            np.where(flip, corners[1], corners[2])
    face_n = _face_normal_columns(points, corners)
    degenerate = _zero_area_columns(face_n)
    if degenerate.any():
        dropped = [int(degenerate.sum())] if single else \
            np.bincount(tri_mesh[degenerate], minlength=len(raws)).tolist()
        for raw, count in zip(raws, dropped, strict=True):
            if count:
                log.warn(f"{raw.path}: {count} zero-area triangle(s) dropped", True)
        keep = ~degenerate
        corners, face_n = [c[keep] for c in corners], [f[keep] for f in face_n]
        tri_face = tri_face[keep]
        tri_mesh = None if single else tri_mesh[keep]
    # the final dtypes once for all meshes: the per-mesh slices below are then views
    smooth = _smooth_normals_by_columns(points.shape[0], corners, face_n).astype(np.float32)
    del face_n
    local_tris = np.empty((len(tri_face), 3), np.uint32)
    if single:  # one large mesh: its own indices, without a batch's offsets
        for c, column in enumerate(corners):
            local_tris[:, c] = column
        local_face = tri_face
        tri_bounds = np.array([0, len(tri_face)])
    else:
        offsets = point_start[tri_mesh]
        for c, column in enumerate(corners):
            local_tris[:, c] = column - offsets
        del offsets
        local_face = tri_face - face_start[tri_mesh]
        tri_bounds = np.searchsorted(tri_mesh, np.arange(len(raws) + 1))
    del corners
    # per-vertex attributes for the whole batch, then views per mesh: per-mesh numpy calls hold
    # the GIL and would serialize the worker threads (see start_meshes)
    positions = np.ascontiguousarray(points, dtype=np.float32)
    uvs = np.zeros((points.shape[0], 2), dtype=np.float32)
    colors = np.repeat(np.array([r.color_fallback for r in raws], dtype=np.float32), n_points, axis=0)
    # each mesh's box here, off the main thread (extract_scene bounds every instance by it)
    bounds = np.stack([np.minimum.reduceat(positions, point_start[:-1]),
                       np.maximum.reduceat(positions, point_start[:-1])], axis=1).astype(np.float64)
    out: list[MeshArrays | None] = []
    tri_bounds, point_start = tri_bounds.tolist(), point_start.tolist()  # Python ints slice faster
    for i, raw in enumerate(raws):
        a, b = tri_bounds[i], tri_bounds[i + 1]
        if a == b:
            out.append(None)
            continue
        p0, p1 = point_start[i], point_start[i + 1]
        normals = smooth[p0:p1]
        if raw.attrs:
            n = p1 - p0

            def gather(values, interp, n=n):
                return np.repeat(values[:1], n, axis=0) if interp == "constant" else values

            if "normals" in raw.attrs:
                normals = _normalize(gather(*raw.attrs["normals"]).astype(np.float64)).astype(np.float32)
            _fill_attributes(raw, gather, uvs[p0:p1], colors[p0:p1])
        out.append(MeshArrays(positions=positions[p0:p1], normals=normals, uvs=uvs[p0:p1],
                              colors=colors[p0:p1], indices=local_tris[a:b], tri_face=local_face[a:b],
                              subdivided=raw.subdivided, bounds=bounds[i]))
    return out


def _end_to_end(raws: list[_Raw], point_offsets: np.ndarray | None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The meshes' points, face counts and indices end to end, the indices offset into the
    joined points by each mesh's ``point_offsets`` (None: left as they are); one mesh's own
    arrays, not copies (a large mesh is one chunk)."""
    if len(raws) == 1:
        return raws[0].points, raws[0].counts, raws[0].indices
    indices = np.concatenate([r.indices for r in raws])
    if point_offsets is not None:
        indices = indices + np.repeat(point_offsets, [r.indices.size for r in raws])
    return (np.concatenate([r.points for r in raws]), np.concatenate([r.counts for r in raws]),
            indices)


_NAN = "points contain NaN or infinite values"
_TOPOLOGY = "face counts and indices do not match the points"


def _problems(raws: list[_Raw]) -> list[str | None]:
    """What makes each mesh unusable (None: nothing), checked for all meshes in a few calls."""
    point_start = np.concatenate([[0], np.cumsum([len(r.points) for r in raws])[:-1]])
    face_start = np.concatenate([[0], np.cumsum([r.counts.size for r in raws])[:-1]])
    corner_start = np.concatenate([[0], np.cumsum([r.indices.size for r in raws])[:-1]])
    points, counts, indices = _end_to_end(raws, None)
    finite = np.isfinite(points)
    # the common case in one reduction; rows (a slow reduction over 3 columns) only if needed
    finite = np.ones(len(raws), dtype=bool) if finite.all() else \
        np.logical_and.reduceat(finite.all(axis=1), point_start)
    corners = np.add.reduceat(counts, face_start)
    low = np.minimum.reduceat(indices, corner_start)
    high = np.maximum.reduceat(indices, corner_start)
    n_points = np.array([len(r.points) for r in raws])
    n_corners = np.array([r.indices.size for r in raws])
    broken = (corners != n_corners) | (low < 0) | (high >= n_points)
    out: list[str | None] = [None] * len(raws)
    for i in np.flatnonzero(~finite | broken):
        out[i] = _NAN if not finite[i] else _TOPOLOGY
    return out


class MeshResults:
    """start_meshes' answers, by request: each chunk of meshes is triangulated on the worker
    pool as soon as it is read, so a caller that takes them in order finishes the first
    meshes (on the main thread, which holds the GIL for USD) while later chunks run."""

    def __init__(self, count: int, cache: StaticMeshCache | None):
        self._out: list[MeshArrays | None] = [None] * count
        self._running: dict[int, tuple[list[int], Future]] = {}  # request -> its chunk
        self._keep: dict[int, tuple] = {}  # request -> cache key, for static meshes read now
        self._cache = cache

    def get(self, i: int) -> MeshArrays | None:
        """Request ``i``'s arrays, waiting for its chunk if it is still running."""
        chunk = self._running.get(i)
        if chunk is not None:
            indices, future = chunk
            for j, arrays in zip(indices, future.result(), strict=True):
                self._out[j] = arrays
                del self._running[j]
        key = self._keep.pop(i, None)
        if key is not None and self._out[i] is not None:
            self._cache.put(key, self._out[i])
        return self._out[i]

def start_meshes(requests: list[tuple[UsdGeom.Mesh | Usd.Prim, PrimvarSource, str]],
                 time: Usd.TimeCode, authored_names: list | None = None,
                 inherited: list[dict] | None = None,
                 cache: StaticMeshCache | None = None,
                 refine_level: int = 0,
                 posed: dict[str, Pose] | None = None,
                 velocity_base: Usd.TimeCode | None = None) -> MeshResults:
    """Read the meshes given as (mesh or its prim, the primvars its vertex colour carries, UV
    primvar name) and start triangulating them: their triangles and per-vertex attributes,
    None for a mesh that is unusable (with a warning) or empty, come from the MeshResults.
    ``authored_names``: per request, its prim's authored property names where the caller has
    already asked USD for them (None: asked here); ``inherited``: per request, the constant
    primvars the mesh inherits from its ancestors (UsdGeomPrimvarsAPI), used where it authors
    none of its own.
    ``cache``: a frame range's static meshes, reused instead of read (scene/mesh_cache.py);
    ``refine_level``: refinement steps for subdivision surfaces (scene/subdivision.py);
    ``posed``: the skinned meshes at this time by path (scene/skel.py), read once and posed
    each frame; ``velocity_base``: the frame of a scene read at a shutter time, from which
    meshes with velocities move (time_varying.points_at)."""
    results = MeshResults(len(requests), cache)
    chunk: list[tuple[int, _Raw]] = []
    started = False  # a chunk is on the pool: so is every later one
    faces = 0
    for i, (mesh, color, uv) in enumerate(requests):
        above = inherited[i] if inherited else None
        pose = posed.get(str(mesh.GetPath())) if posed else None
        if pose is not None:
            raw = _posed(pose, StaticMeshCache.key(mesh, color, uv, above) + (refine_level,),
                         partial(_read, mesh, time, color, uv,
                                 authored_names[i] if authored_names else None, above, refine_level))
        elif cache is not None and cache.is_static(mesh, above) \
                and not moves_by_velocity(mesh, velocity_base):
            key = cache.key(mesh, color, uv, above) + (refine_level,)
            found = cache.get(key)
            if found is not None:
                results._out[i] = found
                continue
            results._keep[i] = key
        if pose is None:
            raw = _read(mesh, time, color, uv, authored_names[i] if authored_names else None,
                        above, refine_level, velocity_base)
        if raw is None:
            continue
        if faces >= _CHUNK_FACES:
            # Reading holds the GIL (USD's Python API); triangulation is numpy, which releases
            # it in its large operations: a full chunk runs on the pool while the next is read
            _submit(chunk, results, parallel=True)
            started, chunk, faces = True, [], 0
        chunk.append((i, raw))
        faces += raw.counts.size
    _submit(chunk, results, parallel=started)
    return results


def _posed(pose: Pose, key: tuple, read) -> _Raw | None:
    """A skinned mesh as read (``read()``; once per ``key`` for a mesh that cannot vary), with
    its points and authored normals posed: vertex and face-varying normals turn with their
    points, others give way to smooth normals of the posed points."""
    target = pose.target
    raw = target.raw.get(key) if target.static else None
    if raw is None:
        raw = read()
        if raw is None:
            return None
        if target.static:
            target.raw[key] = raw
    points = pose.points(raw.points)
    if points is None:
        return raw
    attrs = dict(raw.attrs)
    if "normals" in attrs:
        values, interp = attrs["normals"]
        if interp in ("vertex", "varying") and len(values) == len(points):
            attrs["normals"] = (pose.normals(values), interp)
        elif interp == "faceVarying":
            attrs["normals"] = (pose.normals(values, raw.indices.astype(np.int64)), interp)
        else:
            del attrs["normals"]
    return replace(raw, points=points.astype(np.float32), attrs=attrs)


_WORKERS = max(1, min(4, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                      else os.cpu_count() or 1))
_CHUNK_FACES = 50_000  # below this, handing work to a thread costs more than it gains
_POOL: ThreadPoolExecutor | None = None
_SWITCH_INTERVAL = 0.0005  # s, during extraction (docs/benchmarks.md)


def _submit(chunk: list[tuple[int, _Raw]], results: MeshResults, parallel: bool) -> None:
    """Check and triangulate a chunk of read meshes: started on the worker pool (parallel),
    else done here, straight into ``results``."""
    if not chunk:
        return
    indices, raws = [i for i, _ in chunk], [r for _, r in chunk]
    if not parallel or _WORKERS == 1:
        for i, arrays in zip(indices, _process(raws), strict=True):
            results._out[i] = arrays
        return
    global _POOL
    if _POOL is None:
        _POOL = ThreadPoolExecutor(_WORKERS, thread_name_prefix="usdrender-meshes")
    running = (indices, _POOL.submit(_process, raws))
    results._running.update(dict.fromkeys(indices, running))


@contextmanager
def gil_handed_over() -> Iterator[None]:
    """A shorter GIL switch interval while the main thread reads USD beside the mesh workers:
    a worker wanting the GIL back after each large numpy operation otherwise waits for the
    main thread's Python to give it up, up to the default 5 ms, dozens of times a chunk."""
    was = sys.getswitchinterval()
    sys.setswitchinterval(min(was, _SWITCH_INTERVAL))
    try:
        yield
    finally:
        sys.setswitchinterval(was)


def _process(raws: list[_Raw]) -> list[MeshArrays | None]:
    """Unusable meshes warned about and dropped, the rest triangulated: those with per-corner
    primvars one by one, all others in one batch."""
    out: list[MeshArrays | None] = [None] * len(raws)
    simple = []
    raws = list(raws)
    for i, (raw, problem) in enumerate(zip(raws, _problems(raws), strict=True)):
        if problem:
            log.warn(f"{raw.path}: {problem}; mesh skipped", True)
            continue
        if raw.tags is not None:
            raw = raws[i] = _refined(raw)
            if raw.counts.size == 0:
                continue  # every face a hole
        if raw.per_corner:
            out[i] = _single(raw)
        else:
            simple.append(i)
    if simple:
        for i, arrays in zip(simple, _batch([raws[i] for i in simple]), strict=True):
            out[i] = arrays
    for raw, arrays in zip(raws, out, strict=True):
        if raw.face_parent is not None and arrays is not None:
            arrays.tri_face = raw.face_parent[arrays.tri_face]  # GeomSubsets name authored faces
    return out


def extract_mesh(mesh: UsdGeom.Mesh, time: Usd.TimeCode, use_display_color: bool,
                 uv_primvar: str = "st", refine_level: int = 0) -> MeshArrays | None:
    """Triangles and per-vertex attributes of one mesh; None (with a warning) if unusable."""
    color = PrimvarSource("displayColor", FALLBACK_DISPLAY_COLOR) if use_display_color \
        else PrimvarSource()
    return start_meshes([(mesh, color, uv_primvar)], time, refine_level=refine_level).get(0)
