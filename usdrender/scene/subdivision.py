"""Uniform refinement of subdivision surfaces (Catmull-Clark and Loop), vectorized with numpy.

Hydra Storm refines a mesh whose ``subdivisionScheme`` is not ``none`` (the schema's fallback is
``catmullClark``) by a level that comes from the render's complexity (usdview's and usdrecord's
``--complexity``: low 0, medium 1, high 2, veryhigh 3). At level 0 it draws the control cage, as
usdrender does by default. Each level here applies one step of the scheme's rules to every face:
a Catmull-Clark step turns an n-gon into n quads, a Loop step a triangle into four. The refined
mesh is drawn as polygons (its smooth normals come from the refined points), which at level 3 is
within a fraction of a percent of the limit surface.

What the rules follow (UsdGeomMesh's subdivision tags, as OpenSubdiv reads them):

- boundary edges and edges shared by more than two faces are infinitely sharp;
  ``interpolateBoundary`` ``edgeAndCorner`` (the fallback) also pins boundary vertices of one
  face, ``edgeOnly`` smooths them along the boundary, and ``none`` leaves the faces on the
  boundary undrawn (they still shape their neighbours), as OpenSubdiv does;
- ``creaseIndices`` / ``creaseLengths`` / ``creaseSharpnesses`` sharpen edges, and
  ``cornerIndices`` / ``cornerSharpnesses`` vertices: a sharpness of 1 or more follows the
  sharp rule for that level, a fractional one blends the smooth and the sharp rules, and each
  level lowers every sharpness by 1 (OpenSubdiv's uniform creasing);
- ``holeIndices`` faces are refined (they shape their neighbours) but not drawn.

Not followed: ``triangleSubdivisionRule = smooth`` (triangles get the plain Catmull-Clark
weights), Chaikin crease smoothing, and ``faceVaryingLinearInterpolation``: face-varying
primvars (UVs) are refined bilinearly, which matches OpenSubdiv's ``all`` setting and differs
from its fallback (``cornersPlus1``) by the UV distortion near seams.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

COMPLEXITY_LEVELS = {"low": 0, "medium": 1, "high": 2, "veryhigh": 3}  # usdrecord's names
SCHEMES = ("catmullClark", "loop", "bilinear", "none")
BOUNDARY_RULES = ("edgeAndCorner", "edgeOnly", "none")


@dataclass
class SubdivTags:
    """A mesh's subdivision scheme and tags, as authored (UsdGeomMesh)."""

    scheme: str = "catmullClark"
    boundary: str = "edgeAndCorner"
    crease_indices: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    crease_lengths: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    crease_sharpness: np.ndarray = field(default_factory=lambda: np.zeros(0))
    corner_indices: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    corner_sharpness: np.ndarray = field(default_factory=lambda: np.zeros(0))
    holes: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))


@dataclass
class SubdivMesh:
    """A polygon mesh and the data refined with it.

    ``vertex``: (points, K) data refined with the scheme's weights (positions and vertex
    primvars); ``varying``: (points, K) data refined linearly; ``face_varying``: (corners, K)
    data refined bilinearly within each face; ``parent_face``: the control face each face
    comes from; ``hole``: per face, not drawn; the crease arrays hold sharp edges as sorted
    point pairs (``crease_lo`` < ``crease_hi``) with their sharpness."""

    counts: np.ndarray
    indices: np.ndarray
    vertex: np.ndarray
    varying: np.ndarray | None = None
    face_varying: np.ndarray | None = None
    parent_face: np.ndarray | None = None
    hole: np.ndarray | None = None
    crease_lo: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    crease_hi: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    crease_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    corner_s: np.ndarray | None = None  # (points,) vertex sharpness
    pin_boundary_corners: bool = True  # interpolateBoundary edgeAndCorner

    @property
    def n_points(self) -> int:
        return self.vertex.shape[0]


def refine_level(complexity: str) -> int:
    return COMPLEXITY_LEVELS[complexity]


def check_complexity(complexity: str) -> None:
    """--complexity checked before a stage is opened (exit 2 naming the value)."""
    from usdrender.errors import InputError

    if complexity not in COMPLEXITY_LEVELS:
        raise InputError(f"--complexity {complexity}: expected one of {', '.join(COMPLEXITY_LEVELS)}")


def prepare(counts: np.ndarray, indices: np.ndarray, vertex: np.ndarray, tags: SubdivTags,
            varying: np.ndarray | None = None, face_varying: np.ndarray | None = None) -> SubdivMesh:
    """The control mesh with its tags in the form the refinement steps read."""
    counts = np.asarray(counts, np.int64)
    indices = np.asarray(indices, np.int64)
    n_points = vertex.shape[0]
    lo, hi, s = _crease_edges(tags, n_points)
    corner_s = None  # most meshes author no corners: no per-point array to carry
    ok = (tags.corner_indices >= 0) & (tags.corner_indices < n_points)
    if tags.corner_indices.size and tags.corner_sharpness.size == tags.corner_indices.size:
        corner_s = np.zeros(n_points)
        np.maximum.at(corner_s, tags.corner_indices[ok], tags.corner_sharpness[ok])
    hole = np.zeros(counts.size, bool)
    holes = tags.holes[(tags.holes >= 0) & (tags.holes < counts.size)]
    hole[holes] = True
    mesh = SubdivMesh(counts, indices, np.asarray(vertex, np.float64), varying, face_varying,
                      np.arange(counts.size), hole, lo, hi, s, corner_s,
                      tags.boundary != "edgeOnly")
    if tags.boundary == "none":
        mesh.hole |= _touches_boundary(counts, indices, n_points)
    return mesh


def refine(mesh: SubdivMesh, scheme: str, levels: int) -> SubdivMesh:
    """``levels`` steps of ``scheme`` (catmullClark or loop)."""
    step = _catmull_clark_step if scheme == "catmullClark" else _loop_step
    for _ in range(levels):
        mesh = step(mesh)
    return mesh


def drawn(mesh: SubdivMesh) -> SubdivMesh:
    """The mesh without its hole faces."""
    if mesh.hole is None or not mesh.hole.any():
        return mesh
    keep = ~mesh.hole
    corner_keep = np.repeat(keep, mesh.counts)
    return replace(mesh, counts=mesh.counts[keep], indices=mesh.indices[corner_keep],
                   face_varying=None if mesh.face_varying is None else mesh.face_varying[corner_keep],
                   parent_face=mesh.parent_face[keep], hole=None)


# -- topology ----------------------------------------------------------------------------------
@dataclass
class _Edges:
    """Every corner's half-edge (corner -> next corner of its face) and the unique edges."""

    face: np.ndarray  # (C,) face of each corner
    next: np.ndarray  # (C,) next corner in the face
    prev: np.ndarray  # (C,) previous corner in the face
    edge: np.ndarray  # (C,) edge id of the half-edge starting at the corner
    v0: np.ndarray  # (E,) lower point of each edge
    v1: np.ndarray  # (E,) higher point
    faces: np.ndarray  # (E,) number of faces sharing each edge


def _edges(counts: np.ndarray, indices: np.ndarray, n_points: int) -> _Edges:
    face = np.repeat(np.arange(counts.size), counts)
    start = np.cumsum(counts) - counts
    local = np.arange(indices.size) - start[face]
    size = counts[face]
    nxt = start[face] + (local + 1) % size
    prv = start[face] + (local - 1) % size
    a, b = indices, indices[nxt]
    keys = np.minimum(a, b) * n_points + np.maximum(a, b)
    unique, edge = np.unique(keys, return_inverse=True)
    return _Edges(face, nxt, prv, edge.reshape(-1), unique // n_points, unique % n_points,
                  np.bincount(edge.reshape(-1), minlength=unique.size))


def _touches_boundary(counts: np.ndarray, indices: np.ndarray, n_points: int) -> np.ndarray:
    e = _edges(counts, indices, n_points)
    on_boundary = np.zeros(n_points, bool)
    boundary = e.faces == 1
    on_boundary[e.v0[boundary]] = True
    on_boundary[e.v1[boundary]] = True
    return np.logical_or.reduceat(on_boundary[indices], np.cumsum(counts) - counts)


def _crease_edges(tags: SubdivTags, n_points: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Authored creases as sorted point pairs with their sharpness (a crease of n points is
    n - 1 edges; one sharpness per crease or one per edge, as UsdGeomMesh allows)."""
    lengths, ids, sharp = tags.crease_lengths, tags.crease_indices, tags.crease_sharpness
    empty = (np.zeros(0, np.int64),) * 2 + (np.zeros(0),)
    if lengths.size == 0 or lengths.sum() != ids.size or (lengths < 2).any():
        return empty
    crease = np.repeat(np.arange(lengths.size), lengths)
    same = crease[1:] == crease[:-1]  # consecutive points of one crease make an edge
    a, b = ids[:-1][same], ids[1:][same]
    if sharp.size == lengths.size:
        s = sharp[crease[:-1][same]]
    elif sharp.size == a.size:
        s = sharp
    else:
        return empty
    ok = (a >= 0) & (b >= 0) & (a < n_points) & (b < n_points) & (a != b) & (s > 0)
    return np.minimum(a, b)[ok], np.maximum(a, b)[ok], np.asarray(s, np.float64)[ok]


def _edge_sharpness(mesh: SubdivMesh, e: _Edges) -> np.ndarray:
    """Per edge: its crease sharpness, infinite on boundaries and non-manifold edges."""
    s = np.zeros(e.v0.size)
    if mesh.crease_s.size:
        n = mesh.n_points
        keys = e.v0 * n + e.v1
        crease_keys = mesh.crease_lo * n + mesh.crease_hi
        order = np.argsort(crease_keys)
        crease_keys, crease_s = crease_keys[order], mesh.crease_s[order]
        at = np.clip(np.searchsorted(crease_keys, keys), 0, crease_keys.size - 1)
        found = crease_keys[at] == keys
        s[found] = crease_s[at[found]]
    s[e.faces != 2] = np.inf
    return s


def _scatter(index: np.ndarray, values: np.ndarray, size: int) -> np.ndarray:
    """Sums of the rows of ``values`` by ``index`` (one bincount per column)."""
    out = np.empty((size, values.shape[1]))
    for column in range(values.shape[1]):
        out[:, column] = np.bincount(index, weights=values[:, column], minlength=size)
    return out


def _blend(smooth: np.ndarray, sharp: np.ndarray, s: np.ndarray) -> np.ndarray:
    """The smooth rule below sharpness 0, the sharp one at 1 and above, linear between."""
    t = np.clip(s, 0.0, 1.0)[:, None]
    return smooth + (sharp - smooth) * t


def _vertex_points(mesh: SubdivMesh, e: _Edges, edge_s: np.ndarray, smooth: np.ndarray) -> np.ndarray:
    """Each point's new position: ``smooth`` (the scheme's interior rule) where fewer than two
    sharp edges meet, the crease rule where two do, the point itself at corners."""
    v, n = mesh.vertex, mesh.n_points
    sharp = edge_s > 0
    a, b, s = e.v0[sharp], e.v1[sharp], edge_s[sharp]
    n_sharp = np.bincount(a, minlength=n) + np.bincount(b, minlength=n)
    # the sharp edges' mean sharpness (infinite ones count as 1) sets how sharp the vertex is
    s_sum = np.bincount(a, weights=np.minimum(s, 1.0), minlength=n) + \
        np.bincount(b, weights=np.minimum(s, 1.0), minlength=n)
    vertex_s = s_sum / np.maximum(n_sharp, 1)
    crease = (6.0 * v + _scatter(a, v[b], n) + _scatter(b, v[a], n)) / 8.0
    out = smooth.copy()
    two = n_sharp == 2
    out[two] = _blend(smooth[two], crease[two], vertex_s[two])
    many = n_sharp > 2
    out[many] = _blend(smooth[many], v[many], vertex_s[many])
    corner_s = mesh.corner_s if mesh.corner_s is not None else np.zeros(n)
    if mesh.pin_boundary_corners:
        # a boundary point of a single face (two boundary edges, nothing else) is a corner
        valence = np.bincount(e.v0, minlength=n) + np.bincount(e.v1, minlength=n)
        boundary = np.bincount(e.v0[e.faces == 1], minlength=n) + \
            np.bincount(e.v1[e.faces == 1], minlength=n)
        corner_s = np.where((valence == 2) & (boundary == 2), np.inf, corner_s)
    pinned = corner_s > 0
    out[pinned] = _blend(out[pinned], v[pinned], corner_s[pinned])
    return out


def _child_creases(mesh: SubdivMesh, e: _Edges, edge_point: np.ndarray) -> dict:
    """Authored creases carried to the child edges (point to edge point, edge point to point)
    with their sharpness lowered by 1; creases between points no edge joins are dropped."""
    if not mesh.crease_s.size:
        return {}
    n = mesh.n_points
    keys = e.v0 * n + e.v1
    order = np.argsort(keys)
    wanted = mesh.crease_lo * n + mesh.crease_hi
    at = order[np.clip(np.searchsorted(keys[order], wanted), 0, keys.size - 1)]
    keep = (keys[at] == wanted) & (mesh.crease_s > 1.0)
    at, s = at[keep], mesh.crease_s[keep] - 1.0
    mid = edge_point[at]
    lo = np.concatenate([e.v0[at], mid])
    hi = np.concatenate([mid, e.v1[at]])
    return {"crease_lo": np.minimum(lo, hi), "crease_hi": np.maximum(lo, hi),
            "crease_s": np.concatenate([s, s])}


def _varying_child(values: np.ndarray | None, e: _Edges, face_mean) -> np.ndarray | None:
    if values is None:
        return None
    parts = [values, 0.5 * (values[e.v0] + values[e.v1])]
    if face_mean is not None:
        parts.append(face_mean(values))
    return np.concatenate(parts)


# -- Catmull-Clark -----------------------------------------------------------------------------
def _catmull_clark_step(mesh: SubdivMesh) -> SubdivMesh:
    counts, indices, v = mesh.counts, mesh.indices, mesh.vertex
    n, n_faces = mesh.n_points, counts.size
    e = _edges(counts, indices, n)
    n_edges = e.v0.size
    starts = np.cumsum(counts) - counts

    def face_mean(values: np.ndarray) -> np.ndarray:
        return np.add.reduceat(values[indices], starts, axis=0) / counts[:, None]

    face_point = face_mean(v)
    edge_s = _edge_sharpness(mesh, e)
    mid = 0.5 * (v[e.v0] + v[e.v1])
    # interior edges: the mean of their two points and two face points
    faces_sum = _scatter(e.edge, face_point[e.face], n_edges)
    smooth_edge = (v[e.v0] + v[e.v1] + faces_sum) / 4.0
    edge_point = _blend(smooth_edge, mid, edge_s)
    # interior points: (F + 2R + (valence - 3) P) / valence
    valence = (np.bincount(e.v0, minlength=n) + np.bincount(e.v1, minlength=n)).astype(np.float64)
    n_adjacent = np.bincount(indices, minlength=n).astype(np.float64)
    f_mean = _scatter(indices, face_point[e.face], n) / np.maximum(n_adjacent, 1)[:, None]
    r_mean = (_scatter(e.v0, mid, n) + _scatter(e.v1, mid, n)) / np.maximum(valence, 1)[:, None]
    smooth = (f_mean + 2.0 * r_mean + (valence - 3.0)[:, None] * v) / np.maximum(valence, 1)[:, None]
    smooth[valence == 0] = v[valence == 0]  # points no face uses stay where they are
    vertex_point = _vertex_points(mesh, e, edge_s, smooth)

    edge_ids = n + np.arange(n_edges)
    face_ids = n + n_edges + np.arange(n_faces)
    # corner c of face f becomes the quad (c, edge c -> next, centre of f, edge prev -> c)
    quads = np.empty((indices.size, 4), np.int64)
    quads[:, 0] = indices
    quads[:, 1] = edge_ids[e.edge]
    quads[:, 2] = face_ids[e.face]
    quads[:, 3] = quads[e.prev, 1]
    fv = mesh.face_varying
    if fv is not None:
        fv_face = np.add.reduceat(fv, starts, axis=0) / counts[:, None]
        fv = np.stack([fv, 0.5 * (fv + fv[e.next]), fv_face[e.face], 0.5 * (fv[e.prev] + fv)],
                      1).reshape(-1, fv.shape[1])
    return SubdivMesh(np.full(indices.size, 4, np.int64), quads.reshape(-1),
                      np.concatenate([vertex_point, edge_point, face_point]),
                      _varying_child(mesh.varying, e, face_mean), fv,
                      mesh.parent_face[e.face], None if mesh.hole is None else mesh.hole[e.face],
                      pin_boundary_corners=mesh.pin_boundary_corners,
                      **_child_creases(mesh, e, edge_ids) | _pad_corners(mesh, n_edges + n_faces))


def _pad_corners(mesh: SubdivMesh, new_points: int) -> dict:
    """Child point sharpness: the parent's lowered by 1, none on the new points."""
    if mesh.corner_s is None:
        return {"corner_s": None}
    return {"corner_s": np.concatenate([np.maximum(mesh.corner_s - 1.0, 0.0), np.zeros(new_points)])}


# -- Loop --------------------------------------------------------------------------------------
def _loop_step(mesh: SubdivMesh) -> SubdivMesh:
    """One Loop step; every face must be a triangle (the caller checks)."""
    indices, v, n = mesh.indices, mesh.vertex, mesh.n_points
    e = _edges(mesh.counts, indices, n)
    n_edges = e.v0.size
    edge_s = _edge_sharpness(mesh, e)
    mid = 0.5 * (v[e.v0] + v[e.v1])
    # interior edges: 3/8 of their points and 1/8 of the two opposite ones
    opposite = _scatter(e.edge, v[indices[e.prev]], n_edges)
    smooth_edge = 0.375 * (v[e.v0] + v[e.v1]) + 0.125 * opposite
    edge_point = _blend(smooth_edge, mid, edge_s)
    valence = (np.bincount(e.v0, minlength=n) + np.bincount(e.v1, minlength=n)).astype(np.float64)
    ring = _scatter(e.v0, v[e.v1], n) + _scatter(e.v1, v[e.v0], n)
    k = np.maximum(valence, 1)
    beta = (0.625 - (0.375 + 0.25 * np.cos(2.0 * np.pi / k)) ** 2) / k  # Loop's weights
    smooth = (1.0 - valence * beta)[:, None] * v + beta[:, None] * ring
    smooth[valence == 0] = v[valence == 0]
    vertex_point = _vertex_points(mesh, e, edge_s, smooth)

    tri = indices.reshape(-1, 3)
    m = (n + e.edge).reshape(-1, 3)  # edge point of corner i -> i + 1
    children = np.stack([np.stack([tri[:, 0], m[:, 0], m[:, 2]], 1),
                         np.stack([m[:, 0], tri[:, 1], m[:, 1]], 1),
                         np.stack([m[:, 2], m[:, 1], tri[:, 2]], 1),
                         np.stack([m[:, 0], m[:, 1], m[:, 2]], 1)], 1)
    fv = mesh.face_varying
    if fv is not None:
        c = fv.reshape(-1, 3, fv.shape[1])
        h = [0.5 * (c[:, i] + c[:, (i + 1) % 3]) for i in range(3)]
        fv = np.stack([c[:, 0], h[0], h[2], h[0], c[:, 1], h[1], h[2], h[1], c[:, 2],
                       h[0], h[1], h[2]], 1).reshape(-1, fv.shape[1])
    parent = np.repeat(mesh.parent_face, 4)
    return SubdivMesh(np.full(parent.size, 3, np.int64), children.reshape(-1),
                      np.concatenate([vertex_point, edge_point]),
                      _varying_child(mesh.varying, e, None), fv, parent,
                      None if mesh.hole is None else np.repeat(mesh.hole, 4),
                      pin_boundary_corners=mesh.pin_boundary_corners,
                      **_child_creases(mesh, e, n + np.arange(n_edges)) | _pad_corners(mesh, n_edges))
