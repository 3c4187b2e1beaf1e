"""Skinning in numpy, vectorized over points: linear blend skinning (LBS), dual-quaternion
skinning (DQS), blend shapes, and the normals that go with each. Matrices act on row vectors,
as in USD (``p' = p @ M``). No USD here: scene/skel.py asks UsdSkel for the inputs."""

from __future__ import annotations

import numpy as np


def apply_blend_shapes(points: np.ndarray, offsets: list[np.ndarray], indices: list[np.ndarray],
                       weights: np.ndarray, shape_of: np.ndarray, sub_shape: np.ndarray) -> np.ndarray:
    """``points`` moved by the sub-shapes (a blend shape's full shape and its inbetweens) with
    their ``weights``; ``shape_of``/``sub_shape`` name each weighted sub-shape's blend shape
    (for its point indices; an empty index list is every point) and its offsets."""
    out = points.copy()
    for w, shape, sub in zip(weights, shape_of, sub_shape, strict=True):
        if w == 0.0 or not len(offsets[sub]):
            continue
        where = indices[shape]
        if where.size:
            np.add.at(out, where, w * offsets[sub])
        else:
            out += w * offsets[sub]
    return out


def blend_matrices(xforms: np.ndarray, joints: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """(N, 4, 4): per point, its joints' (N, K) matrices summed by their weights."""
    return np.einsum("nk,nkij->nij", weights, xforms[joints])


def lbs_points(points: np.ndarray, geom_bind: np.ndarray, xforms: np.ndarray, joints: np.ndarray,
               weights: np.ndarray) -> np.ndarray:
    """Linear blend skinning: each point, taken to the skeleton's bind space by ``geom_bind``,
    moved by the weighted sum of its joints' skinning transforms (J, 4, 4)."""
    bound = points @ geom_bind[:3, :3] + geom_bind[3, :3]
    blended = blend_matrices(xforms, joints, weights)
    return np.einsum("ni,nij->nj", bound, blended[:, :3, :3]) + blended[:, 3, :3]


def lbs_normals(normals: np.ndarray, geom_bind: np.ndarray, xforms: np.ndarray,
                joints: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Normals skinned with the inverse transposes of the matrices that move the points."""
    bound = normals @ _inverse_transpose(geom_bind[None, :3, :3])[0]
    blended = np.einsum("nk,nkij->nij", weights, _inverse_transpose(xforms[:, :3, :3])[joints])
    return _unit(np.einsum("ni,nij->nj", bound, blended))


def _inverse_transpose(m: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.swapaxes(np.linalg.pinv(m), -1, -2)


def _unit(v: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, length, out=np.zeros_like(v), where=length > 0)


# -- dual quaternions: (w, x, y, z) real part, (w, x, y, z) dual part -----------------------------

def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def _quat_from_rotation(r: np.ndarray) -> np.ndarray:
    """(J, 4) unit quaternions of (J, 3, 3) row-vector rotation matrices (``p' = p @ r``)."""
    m = np.swapaxes(r, -1, -2)  # the column-vector matrix
    trace = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    cases = np.stack([trace, m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    pick = np.argmax(cases, axis=1)  # the largest component, for a stable square root
    q = np.empty((len(m), 4))
    for case in range(4):  # four formulas, each over the joints that need it
        sel = pick == case
        if not sel.any():
            continue
        a = m[sel]
        if case == 0:
            s = np.sqrt(1.0 + trace[sel]) * 2
            q[sel] = np.stack([s / 4, (a[:, 2, 1] - a[:, 1, 2]) / s, (a[:, 0, 2] - a[:, 2, 0]) / s,
                               (a[:, 1, 0] - a[:, 0, 1]) / s], axis=1)
        else:
            i = case - 1
            j, k = (i + 1) % 3, (i + 2) % 3
            s = np.sqrt(np.maximum(1.0 + a[:, i, i] - a[:, j, j] - a[:, k, k], 0.0)) * 2
            out = np.empty((sel.sum(), 4))
            out[:, 0] = (a[:, k, j] - a[:, j, k]) / s
            out[:, 1 + i] = s / 4
            out[:, 1 + j] = (a[:, j, i] + a[:, i, j]) / s
            out[:, 1 + k] = (a[:, k, i] + a[:, i, k]) / s
            q[sel] = out
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _rotation_and_stretch(linear: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(J, 3, 3) row-vector linear parts split as ``stretch @ rotation`` (the stretch, scale
    and shear, applied first), by the polar decomposition."""
    u, _, vt = np.linalg.svd(linear)
    rotation = u @ vt
    flip = np.linalg.det(rotation) < 0  # a mirror: keep a proper rotation, the stretch mirrors
    if flip.any():
        u[flip, :, -1] *= -1
        rotation = u @ vt
    return rotation, linear @ np.swapaxes(rotation, -1, -2)


def dqs_parts(xforms: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per joint: the real and dual quaternions of its rigid part, and its (3, 3) stretch."""
    rotation, stretch = _rotation_and_stretch(xforms[:, :3, :3])
    real = _quat_from_rotation(rotation)
    t = np.concatenate([np.zeros((len(xforms), 1)), xforms[:, 3, :3]], axis=1)
    return real, 0.5 * _quat_mul(t, real), stretch


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectors ``v`` (N, 3) turned by unit quaternions ``q`` (N, 4)."""
    w, u = q[:, :1], q[:, 1:]
    c = np.cross(u, v)
    return v + 2.0 * (w * c + np.cross(u, c))


def _blend_dq(xforms: np.ndarray, joints: np.ndarray, weights: np.ndarray):
    real, dual, stretch = dqs_parts(xforms)
    qr, qd = real[joints], dual[joints]  # (N, K, 4)
    # the shortest way round: each influence on the same side as the strongest one (as UsdSkel)
    strongest = qr[np.arange(len(qr)), np.argmax(weights, axis=1)]
    sign = np.where(np.einsum("nkc,nc->nk", qr, strongest) < 0, -1.0, 1.0) * weights
    br = np.einsum("nk,nkc->nc", sign, qr)
    bd = np.einsum("nk,nkc->nc", sign, qd)
    norm = np.linalg.norm(br, axis=1, keepdims=True)
    norm = np.where(norm > 0, norm, 1.0)
    br, bd = br / norm, bd / norm
    bs = np.einsum("nk,nkij->nij", weights, stretch[joints])
    return br, bd, bs


def dqs_points(points: np.ndarray, geom_bind: np.ndarray, xforms: np.ndarray, joints: np.ndarray,
               weights: np.ndarray) -> np.ndarray:
    """Dual-quaternion skinning: the joints' rigid motions blended as dual quaternions, their
    stretch (scale, shear) blended linearly and applied first."""
    bound = points @ geom_bind[:3, :3] + geom_bind[3, :3]
    br, bd, bs = _blend_dq(xforms, joints, weights)
    stretched = np.einsum("ni,nij->nj", bound, bs)
    conj = br * np.array([1.0, -1.0, -1.0, -1.0])
    translation = 2.0 * _quat_mul(bd, conj)[:, 1:]
    return _rotate(br, stretched) + translation


def dqs_normals(normals: np.ndarray, geom_bind: np.ndarray, xforms: np.ndarray,
                joints: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Normals by the joints' inverse-transpose matrices split and blended as points are
    (their stretches blended linearly, as UsdSkel's SkinNormals does)."""
    bound = normals @ _inverse_transpose(geom_bind[None, :3, :3])[0]
    linear = np.zeros_like(xforms)
    linear[:, :3, :3] = _inverse_transpose(xforms[:, :3, :3])
    linear[:, 3, 3] = 1.0
    br, _, bs = _blend_dq(linear, joints, weights)
    return _unit(_rotate(br, np.einsum("ni,nij->nj", bound, bs)))
