"""UsdGeomBasisCurves to triangles: linear and cubic (bezier, bspline, catmullRom) curves with
nonperiodic, periodic and pinned wrap, evaluated at a fixed number of samples per segment, all
curves of a prim at once. Curves with authored normals become ribbons (flat strips of the curve's
width, facing along the normals); curves without them become tubes (circular cross-sections of
the curve's width, framed by parallel transport along each curve). See docs/curves_points.md."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pxr import Usd, UsdGeom

from usdrender import log
from usdrender.scene.meshes import MeshArrays, as_vectors, primvar_values
from usdrender.scene.types import PrimvarSource

DEFAULT_WIDTH = 1.0  # Storm's width for curves without widths, one scene unit
CUBIC_SAMPLES = 8  # evaluated points per cubic segment (plus the segment's end)
TUBE_SIDES = 8  # vertices around a tube

# P(t) = [t^3 t^2 t 1] . M . [P0 P1 P2 P3] for one segment (the UsdGeomBasisCurves bases)
BASES = {
    "bezier": np.array([[-1, 3, -3, 1], [3, -6, 3, 0], [-3, 3, 0, 0], [1, 0, 0, 0]], float),
    "bspline": np.array([[-1, 3, -3, 1], [3, -6, 3, 0], [-3, 0, 3, 0], [1, 4, 1, 0]], float) / 6.0,
    "catmullRom": np.array([[-1, 3, -3, 1], [2, -5, 4, -1], [-1, 0, 1, 0], [0, 2, 0, 0]], float) / 2.0,
}
VSTEP = {"bezier": 3, "bspline": 1, "catmullRom": 1}


@dataclass
class Topology:
    """Every segment of every curve as control-point indices into the (expanded) points."""

    controls: np.ndarray  # (S, 4) cubic or (S, 2) linear: indices into the expanded points
    segment_curve: np.ndarray  # (S,) curve of each segment
    expanded: np.ndarray  # (P',) authored point of each expanded point (pinned phantoms repeat ends)
    periodic: bool


def _pinned_expansion(counts: np.ndarray, starts: np.ndarray, repeat: int) -> tuple[np.ndarray, np.ndarray]:
    """Authored point index of each point after repeating each curve's end points ``repeat``
    times (the phantom points that make a pinned curve reach its ends), and the new counts."""
    grown = counts + 2 * repeat
    curve = np.repeat(np.arange(counts.size), grown)
    k = np.arange(int(grown.sum())) - np.repeat(np.cumsum(grown) - grown, grown)  # index in curve
    return starts[curve] + np.clip(k - repeat, 0, counts[curve] - 1), grown


def curve_topology(counts: np.ndarray, kind: str, basis: str, wrap: str) -> Topology | str:
    """Segments of every curve, or the reason the counts do not describe valid curves."""
    counts = np.asarray(counts, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    expanded = np.arange(int(counts.sum()))
    cubic = kind == "cubic"
    periodic = wrap == "periodic"
    if cubic and wrap == "pinned" and basis in ("bspline", "catmullRom"):
        # as Hydra expands them: bspline ends tripled, catmullRom ends doubled
        expanded, counts = _pinned_expansion(counts, starts, 2 if basis == "bspline" else 1)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    width = 4 if cubic else 2
    step = VSTEP[basis] if cubic else 1
    least = 4 if cubic else 2
    if periodic:
        least = 3 if cubic and step == 1 else least
    if (counts < least).any():
        return f"a curve has fewer than {least} vertices"
    if periodic:
        segs = counts // step if cubic else counts
    else:
        segs = (counts - width) // step + 1
        if cubic and step == 3 and ((counts - 4) % 3).any():
            return "bezier curve vertex counts must be 4 + 3n"
    curve = np.repeat(np.arange(counts.size), segs)
    first = np.cumsum(segs) - segs
    k = np.arange(int(segs.sum())) - np.repeat(first, segs)  # segment index within its curve
    local = k[:, None] * step + np.arange(width)[None]
    if periodic:
        local %= counts[curve][:, None]
    return Topology(starts[curve][:, None] + local, curve, expanded, periodic)


def _segment_weights(kind: str, basis: str, samples: int) -> tuple[np.ndarray, np.ndarray]:
    """(samples, width) weights for positions and their derivatives at t = 0 .. (s-1)/s."""
    t = np.arange(samples) / samples
    if kind != "cubic":
        return np.stack([1 - t, t], 1), np.stack([-np.ones_like(t), np.ones_like(t)], 1)
    powers = np.stack([t ** 3, t ** 2, t, np.ones_like(t)], 1)
    derivs = np.stack([3 * t ** 2, 2 * t, np.ones_like(t), np.zeros_like(t)], 1)
    return powers @ BASES[basis], derivs @ BASES[basis]


def sample(topo: Topology, kind: str, basis: str, samples: int):
    """Samples: ``samples`` per segment plus every nonperiodic curve's end, in curve order, as
    (segment, curve, position weights, derivative weights, t) per sample."""
    w, dw = _segment_weights(kind, basis, samples)
    nseg = topo.controls.shape[0]
    seg = np.repeat(np.arange(nseg), samples)
    local = np.tile(np.arange(samples), nseg)
    weights, dweights = w[local], dw[local]
    t = local / samples
    # the end of each nonperiodic curve: t = 1 of its last segment
    last = np.flatnonzero(np.r_[topo.segment_curve[1:] != topo.segment_curve[:-1], True])
    if not topo.periodic:
        one = np.ones(1)
        if kind == "cubic":
            end_w = np.array([[1, 1, 1, 1]], float) @ BASES[basis]
            end_dw = np.array([[3, 2, 1, 0]], float) @ BASES[basis]
        else:
            end_w, end_dw = np.array([[0.0, 1.0]]), np.array([[-1.0, 1.0]])
        # insert each curve's end after its last segment's samples
        at = (last + 1) * samples
        seg = np.insert(seg, at, last)
        weights = np.insert(weights, at, np.repeat(end_w, len(last), 0), axis=0)
        dweights = np.insert(dweights, at, np.repeat(end_dw, len(last), 0), axis=0)
        t = np.insert(t, at, one.repeat(len(last)))
    curves = topo.segment_curve[seg]
    return seg, curves, weights, dweights, t


def _interpolate(values: np.ndarray, interp: str, topo: Topology, seg: np.ndarray, weights: np.ndarray,
                 t: np.ndarray, curves: np.ndarray, n_curves: int, n_points: int) -> np.ndarray | None:
    """A primvar at every sample: constant, uniform (per curve), vertex (through the basis, as
    the points) or varying (linear between segment ends). Pinned curves' varying primvars (one
    per vertex, their segment count changed by the phantom points) go through the basis."""
    if interp == "constant":
        return np.repeat(values[:1], len(seg), 0)
    if interp == "uniform":
        return values[curves] if len(values) == n_curves else None
    if interp == "varying" and len(topo.expanded) != n_points and len(values) == n_points:
        interp = "vertex"
    if interp == "vertex":
        if len(values) != n_points:
            return None
        v = values[topo.expanded][topo.controls[seg]]  # (N, width, C)
        return np.einsum("nw,nwc->nc", weights, v)
    if interp == "varying":
        # one value per segment end: per curve its segments + 1 (nonperiodic) or its segments
        segs = np.bincount(topo.segment_curve, minlength=n_curves)
        per = segs if topo.periodic else segs + 1
        if len(values) != per.sum():
            return None
        first_value = np.cumsum(per) - per
        first_seg = np.cumsum(segs) - segs
        k = seg - first_seg[curves]
        a = first_value[curves] + k
        b = first_value[curves] + (k + 1) % per[curves] if topo.periodic else a + 1
        return values[a] * (1 - t)[:, None] + values[b] * t[:, None]
    return None


def _normalize(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-30)


def _transport_frames(tangents: np.ndarray, curves: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to each tangent, carried along each curve by parallel
    transport (no twist), vectorized across curves by stepping sample by sample."""
    n = len(tangents)
    first = np.flatnonzero(np.r_[True, curves[1:] != curves[:-1]])
    lengths = np.diff(np.r_[first, n])
    frames = np.zeros_like(tangents)
    t0 = tangents[first]
    ref = np.where((np.abs(t0[:, :1]) < 0.9), [[1.0, 0, 0]], [[0, 1.0, 0]])
    frames[first] = _normalize(np.cross(t0, ref))
    for j in range(1, int(lengths.max()) if n else 0):
        live = lengths > j
        i = first[live] + j
        prev = frames[i - 1]
        t = tangents[i]
        # remove the new tangent's component and renormalize: the rotation-minimizing step
        f = prev - np.einsum("ij,ij->i", prev, t)[:, None] * t
        bad = np.linalg.norm(f, axis=1) < 1e-8
        if bad.any():
            f[bad] = np.cross(t[bad], np.where(np.abs(t[bad][:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
        frames[i] = _normalize(f)
    return frames


def _strips(curves: np.ndarray, across: int, closed: bool, ring_closed: bool) -> np.ndarray:
    """Triangles between consecutive samples of each curve, ``across`` vertices per sample."""
    n = len(curves)
    same = curves[1:] == curves[:-1]
    a = np.flatnonzero(same)  # sample a joins sample a + 1
    b = a + 1
    if closed:
        first = np.flatnonzero(np.r_[True, ~same])
        last = np.r_[first[1:] - 1, n - 1]
        a, b = np.r_[a, last], np.r_[b, first]
    cols = across if ring_closed else across - 1
    j = np.arange(cols)
    j1 = (j + 1) % across
    va = a[:, None] * across
    vb = b[:, None] * across
    q0, q1, q2, q3 = va + j, va + j1, vb + j, vb + j1
    # counter-clockwise seen from the side the normals face (around the ring: from u toward
    # v = t x u; across a ribbon: along t x n)
    tris = np.concatenate([np.stack([q0, q1, q2], -1), np.stack([q1, q3, q2], -1)], axis=1)
    return tris.reshape(-1, 3)


def extract_curves(prim: Usd.Prim, time: Usd.TimeCode, source: PrimvarSource,
                   inherited: dict | None = None) -> MeshArrays | None:
    """Ribbons or tubes for every curve of a UsdGeomBasisCurves; None (with a warning for bad
    data) when there is nothing to draw."""
    schema = UsdGeom.BasisCurves(prim)
    path = prim.GetPath()
    points = as_vectors(schema.GetPointsAttr().Get(time), 3)
    counts = schema.GetCurveVertexCountsAttr().Get(time)
    if points is None or counts is None or not len(points) or not len(counts):
        return None
    counts = np.asarray(counts, dtype=np.int64)
    if counts.sum() != len(points) or (counts < 0).any():
        log.warn(f"{path}: curveVertexCounts add up to {counts.sum()}, not the {len(points)} points; "
                 "curves skipped", True)
        return None
    if not np.isfinite(points).all():
        log.warn(f"{path}: points contain NaN or infinite values; curves skipped", True)
        return None
    kind = str(schema.GetTypeAttr().Get(time))
    basis = str(schema.GetBasisAttr().Get(time))
    wrap = str(schema.GetWrapAttr().Get(time))
    if kind == "cubic" and basis not in BASES:
        log.warn(f"{path}: basis {basis!r} is not bezier, bspline or catmullRom; curves skipped", True)
        return None
    topo = curve_topology(counts, kind, basis, wrap)
    if isinstance(topo, str):
        log.warn(f"{path}: {topo} ({kind} {basis} {wrap}); curves skipped", True)
        return None
    samples = CUBIC_SAMPLES if kind == "cubic" else 1
    seg, curves, weights, dweights, t = sample(topo, kind, basis, samples)
    ctrl = points[topo.expanded][topo.controls[seg]]  # (N, width, 3)
    positions = np.einsum("nw,nwc->nc", weights, ctrl)
    tangents = np.einsum("nw,nwc->nc", dweights, ctrl)
    short = np.linalg.norm(tangents, axis=1) < 1e-12
    if short.any():  # a repeated control point: the chord to the next control stands in
        tangents[short] = ctrl[short, -1] - ctrl[short, 0]
    tangents = _normalize(tangents)
    n_curves = counts.size

    def primvar(values_interp, width: int):
        if values_interp is None:
            return None
        values, interp = values_interp
        out = _interpolate(values[:, :width], interp, topo, seg, weights, t, curves, n_curves,
                           len(points))
        if out is None:
            log.warn(f"{path}: a primvar has {len(values)} values, which do not fit '{interp}' "
                     f"interpolation of {n_curves} curve(s); ignored", True)
        return out

    widths_attr = schema.GetWidthsAttr().Get(time)
    widths = None
    if widths_attr is not None and len(widths_attr):
        interp = str(schema.GetWidthsInterpolation())
        w = np.asarray(widths_attr, dtype=np.float64).reshape(-1, 1)
        bad = ~np.isfinite(w) | (w < 0.0)
        if bad.any():
            # a NaN width would make every bound of the curve NaN; Storm's default width instead
            log.warn(f"{path}: {int(bad.sum())} of {len(w)} widths are negative or not finite "
                     f"(first: {float(w[bad][0])}); those use {DEFAULT_WIDTH}", True)
            w = np.where(bad, DEFAULT_WIDTH, w)
        widths = primvar((w, "constant" if len(w) == 1 else interp), 1)
    widths = np.full(len(positions), DEFAULT_WIDTH) if widths is None else widths[:, 0]
    authored = {pv.GetPrimvarName(): pv for pv in UsdGeom.PrimvarsAPI(prim).GetPrimvarsWithAuthoredValues()}
    for name, pv in (inherited or {}).items():
        authored.setdefault(name, pv)
    colors = np.tile(np.array(source.vertex_value(), np.float32), (len(positions), 1))
    for name, channels in ((source.rgb, slice(0, 3)), (source.a, slice(3, 4))):
        if name:
            found = primvar(primvar_values(authored, name, time, channels.stop - channels.start),
                            channels.stop - channels.start)
            if found is not None:
                colors[:, channels] = found
    normals_attr = schema.GetNormalsAttr().Get(time)
    normals = None
    if normals_attr is not None and len(normals_attr):
        normals = primvar((as_vectors(normals_attr, 3), str(schema.GetNormalsInterpolation())), 3)
    if normals is not None:
        # ribbon: across = the curve's width along tangent x normal; faces along the normal
        n = _normalize(normals - np.einsum("ij,ij->i", normals, tangents)[:, None] * tangents)
        side = _normalize(np.cross(tangents, n)) * (widths / 2)[:, None]
        pos = np.stack([positions - side, positions + side], 1).reshape(-1, 3)
        nrm = np.repeat(n, 2, axis=0)
        tris = _strips(curves, 2, topo.periodic, ring_closed=False)
        across = 2
    else:
        u = _transport_frames(tangents, curves)
        v = np.cross(tangents, u)
        angle = np.arange(TUBE_SIDES) * (2 * np.pi / TUBE_SIDES)
        ring = np.cos(angle)[None, :, None] * u[:, None] + np.sin(angle)[None, :, None] * v[:, None]
        pos = (positions[:, None] + ring * (widths / 2)[:, None, None]).reshape(-1, 3)
        nrm = ring.reshape(-1, 3)
        tris = _strips(curves, TUBE_SIDES, topo.periodic, ring_closed=True)
        across = TUBE_SIDES
    if not len(tris):
        return None
    uvs = np.zeros((len(pos), 2), np.float32)
    arrays = MeshArrays(positions=np.ascontiguousarray(pos, np.float32),
                        normals=np.ascontiguousarray(nrm, np.float32), uvs=uvs,
                        colors=np.ascontiguousarray(np.repeat(colors, across, axis=0), np.float32),
                        indices=np.ascontiguousarray(tris, np.uint32))
    arrays.double_sided = normals is not None  # a ribbon is lit from both sides, as in Storm
    return arrays
