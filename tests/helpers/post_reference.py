"""numpy references for the post-processing passes: tone-map formulas written from their
papers, and small CPU ray casts (ambient occlusion, mirror reflections) on plain geometry."""

from __future__ import annotations

import numpy as np

AGX_INSET = np.array([[0.842479062253094, 0.0423282422610123, 0.0423756549057051],
                      [0.0784335999999992, 0.878468636469772, 0.0784336],
                      [0.0792237451477643, 0.0791661274605434, 0.879142973793104]]).T
AGX_OUTSET = np.array([[1.19687900512017, -0.0528968517574562, -0.0529716355144438],
                       [-0.0980208811401368, 1.15190312990417, -0.0980434501171241],
                       [-0.0990297440797205, -0.0989611768448433, 1.15107367264116]]).T


def _neutral(c: np.ndarray) -> np.ndarray:
    start, desat = 0.76, 0.15
    x = c.min(-1, keepdims=True)
    c = c - np.where(x < 0.08, x - 6.25 * x * x, 0.04)
    peak = c.max(-1, keepdims=True)
    d = 1.0 - start
    new_peak = 1.0 - d * d / (peak + d - start)
    g = 1.0 - 1.0 / (desat * (peak - new_peak) + 1.0)
    compressed = c * new_peak / np.maximum(peak, 1e-12)
    compressed = compressed + (new_peak - compressed) * g
    return np.where(peak < start, c, compressed)


def _agx(c: np.ndarray) -> np.ndarray:
    v = c @ AGX_INSET.T
    v = (np.clip(np.log2(np.maximum(v, 1e-10)), -12.47393, 4.026069) + 12.47393) / (4.026069 + 12.47393)
    v = (15.5 * v**6 - 40.14 * v**5 + 31.96 * v**4 - 6.868 * v**3 + 0.4298 * v**2 + 0.1191 * v
         - 0.00232)
    return np.maximum(v @ AGX_OUTSET.T, 0.0) ** 2.2


def tonemap_reference(hdr: np.ndarray, operator: str, exposure: float = 0.0,
                      white_point: float = 4.0) -> np.ndarray:
    x = np.maximum(hdr.astype(np.float64), 0.0) * 2.0**exposure
    if operator == "none":
        return x
    if operator == "reinhard":
        return x / (1 + x)
    if operator == "reinhard_extended":
        return x * (1 + x / white_point**2) / (1 + x)
    if operator == "aces_fitted":
        return np.clip(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0, 1)
    if operator == "khronos_pbr_neutral":
        return _neutral(x)
    if operator == "agx":
        return _agx(x)
    raise ValueError(operator)


def cosine_directions(count: int) -> np.ndarray:
    """Stratified cosine-weighted directions about +z (a Fibonacci spiral on the disc)."""
    i = np.arange(count) + 0.5
    r = np.sqrt(i / count)
    phi = i * np.pi * (3.0 - np.sqrt(5.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(1.0 - r * r)], -1)


def ray_box_hit(origins: np.ndarray, dirs: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Entry distance of each ray into an axis-aligned box (inf where missed; slab test)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dirs
        t0 = (lo - origins) * inv
        t1 = (hi - origins) * inv
    near = np.nanmax(np.minimum(t0, t1), axis=-1)
    far = np.nanmin(np.maximum(t0, t1), axis=-1)
    return np.where((far >= near) & (far > 0), np.maximum(near, 0.0), np.inf)


def raycast_ao(P: np.ndarray, N: np.ndarray, boxes, radius: float, count: int = 128,
               falloff: float = 0.615) -> np.ndarray:
    """Cosine-weighted ambient obscurance (1 = open) at points P, normals N, against a scene
    of axis-aligned boxes: a hit at distance t occludes fully up to (1 - falloff) * radius,
    fading linearly to nothing at the radius (XeGTAO's falloff; 0 gives a hard radius)."""
    local = cosine_directions(count)
    helper = np.where(np.abs(N[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    T = np.cross(helper, N)
    T /= np.linalg.norm(T, axis=-1, keepdims=True)
    B = np.cross(N, T)
    dirs = (local[None, :, :1] * T[:, None] + local[None, :, 1:2] * B[:, None]
            + local[None, :, 2:] * N[:, None])
    origins = np.broadcast_to((P + N * 1e-3)[:, None], dirs.shape)
    nearest = np.full(dirs.shape[:2], np.inf)
    for lo, hi in boxes:
        nearest = np.minimum(nearest, ray_box_hit(origins, dirs, lo, hi))
    if falloff <= 0.0:
        return 1.0 - (nearest <= radius).mean(axis=1)
    weight = np.clip((radius - nearest) / (falloff * radius), 0.0, 1.0)
    return 1.0 - weight.mean(axis=1)


def _surface_depth(depth_z: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Depth of the visible surface at continuous pixel positions: 1/z interpolated
    bilinearly (exact on planes) where all four texels are covered, else the nearest texel."""
    h, w = depth_z.shape
    x0 = np.clip(np.floor(x).astype(int), 0, w - 2)
    y0 = np.clip(np.floor(y).astype(int), 0, h - 2)
    fx, fy = np.clip(x - x0, 0, 1), np.clip(y - y0, 0, 1)
    quad = np.stack([depth_z[y0, x0], depth_z[y0, x0 + 1], depth_z[y0 + 1, x0],
                     depth_z[y0 + 1, x0 + 1]], -1)
    inv = 1.0 / np.where(quad > 0, quad, np.inf)
    wts = np.stack([(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy], -1)
    with np.errstate(divide="ignore", invalid="ignore"):
        smooth = 1.0 / np.sum(inv * wts, -1)
    nearest = depth_z[np.clip(np.rint(y).astype(int), 0, h - 1), np.clip(np.rint(x).astype(int), 0, w - 1)]
    # one surface across the quad (depths within 10 %): interpolate, else the nearest texel
    same = (quad > 0).all(-1) & (quad.max(-1) < quad.min(-1) * 1.1)
    return np.where(same, smooth, nearest)


def _project(X, world_to_ndc, world_to_camera):
    """NDC (x right, y down) and camera-space depth of world points."""
    homog = np.concatenate([X, np.ones_like(X[:, :1])], -1)
    ndc = homog @ world_to_ndc
    return ndc[:, :2] / ndc[:, 3:4], -(homog @ world_to_camera)[:, 2]


def brute_force_reflections(P, N, cam_pos, depth_z, world_to_ndc, world_to_camera, lighting,
                            max_distance: float, thickness: float, step: float = 0.05,
                            refinements: int = 8):
    """Reflection colour and hit mask per pixel: march each reflected ray in world-space steps
    (shorter than ``thickness``, so a surface the ray passes behind cannot be stepped over),
    project every point with worldtoNDC, and take the first step that passes from in front of
    the depth buffer's surface to behind it (by less than ``thickness``); bisecting that step
    ``refinements`` times places the hit within step / 2^refinements. The colour is the lit
    image there. Returns colour, hit mask and the hit's NDC (x right, y down). Rows of P, N:
    the pixels to trace (world space); depth_z: camera-space depth image."""
    h, w = depth_z.shape
    V = P - cam_pos
    V /= np.linalg.norm(V, axis=-1, keepdims=True)
    R = V - 2 * np.sum(V * N, -1, keepdims=True) * N
    colour = np.zeros(P.shape[:1] + (3,))
    hit_ndc = np.zeros(P.shape[:1] + (2,))
    hit = np.zeros(P.shape[0], bool)
    alive = np.ones(P.shape[0], bool)
    was_in_front = np.zeros(P.shape[0], bool)
    origin = P + N * 1e-3

    def depths(idx, t):
        ndc, ray_z = _project(origin[idx] + R[idx] * t[:, None], world_to_ndc, world_to_camera)
        return ndc, ray_z, _surface_depth(depth_z, ndc[:, 0] * w - 0.5, ndc[:, 1] * h - 0.5)

    for t in np.arange(step, max_distance, step):
        if not alive.any():
            break
        idx = np.flatnonzero(alive)
        ndc, ray_z, scene = depths(idx, np.full(idx.size, t))
        inside = (ndc > 0).all(-1) & (ndc < 1).all(-1) & (ray_z > 0)
        behind = (inside & (scene > 0) & (ray_z >= scene) & (ray_z <= scene + thickness)
                  & was_in_front[idx])
        was_in_front[idx] = (ray_z < scene) | (scene <= 0)
        if behind.any():
            found = idx[behind]
            lo, hi = np.full(found.size, t - step), np.full(found.size, t)
            for _ in range(refinements):  # in front at lo, behind at hi
                mid = 0.5 * (lo + hi)
                _, mid_z, mid_scene = depths(found, mid)
                back = (mid_scene > 0) & (mid_z >= mid_scene)
                lo, hi = np.where(back, lo, mid), np.where(back, mid, hi)
            at, _, _ = depths(found, hi)
            ix = np.clip((at[:, 0] * w).astype(int), 0, w - 1)
            iy = np.clip((at[:, 1] * h).astype(int), 0, h - 1)
            colour[found] = lighting[iy, ix]
            hit[found] = True
            hit_ndc[found] = at
        alive[idx[behind | ~inside]] = False
    return colour, hit, hit_ndc
