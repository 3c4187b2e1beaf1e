"""Which casters each of the dome's visibility directions needs, and where on its map they lie
(docs/lights.md, DomeLight "Occlusion", "Casters per direction"), in numpy.

A caster can hide the sky toward a direction d only from a point below it along d: the casters
whose box does not meet the receivers' box swept along d are left out of that direction's map
(a floor under the whole scene, for every direction above its plane). What is left draws a
rectangle on the map, its casters' outline; a lookup whose taps all fall outside it reads only
the cleared far plane, so common/dome_visibility.glsl answers "lit" there without a fetch."""

from __future__ import annotations

import numpy as np

EMPTY_OUTLINE = (2.0, 2.0, -2.0, -2.0)  # a map with no caster: every point is outside it
_CORNERS = np.array([[i >> k & 1 for k in range(3)] for i in range(8)])  # (8, 3): lo or hi per axis


def casting(boxes: np.ndarray, direction: np.ndarray, receivers) -> np.ndarray:
    """(K,) whether each (K, 2, 3) caster box can hide the sky toward ``direction`` (toward
    the sky) from some point of the box ``receivers`` (lo, hi): a separating-axis test of
    the box against the receivers' box swept along the direction, on the three world axes
    and on the direction itself. Conservative (a caster it keeps may still hide nothing); a
    box that only touches the swept box (a floor under the receivers, for a direction above
    it: a ray leaving the floor upwards never meets it) is left out."""
    lo, hi = (np.asarray(b, dtype=np.float64) for b in receivers)
    d = np.asarray(direction, dtype=np.float64)
    eps = 1e-5 * max(float(np.max(hi - lo)), 1e-9)
    # per axis, the swept box spans [lo, inf) where d rises along it, (-inf, hi] where it falls
    swept_lo = np.where(d > 1e-9, lo, np.where(d < -1e-9, -np.inf, lo))
    swept_hi = np.where(d < -1e-9, hi, np.where(d > 1e-9, np.inf, hi))
    meets = np.all((boxes[:, 1] > swept_lo + eps) & (boxes[:, 0] < swept_hi - eps), axis=1)
    # along d: the caster must rise above the receivers' lowest point
    caster_top = np.where(d > 0.0, boxes[:, 1], boxes[:, 0]) @ d
    receiver_bottom = float(np.where(d > 0.0, lo, hi) @ d)
    return meets & (caster_top > receiver_bottom + eps)


def outline(boxes: np.ndarray, view_projection: np.ndarray) -> np.ndarray:
    """(4,) the rectangle (x min, y min, x max, y max), in the map's normalized coordinates,
    that the (K, 2, 3) boxes' corners project to through an orthographic ``view_projection``;
    EMPTY_OUTLINE for none."""
    if len(boxes) == 0:
        return np.array(EMPTY_OUTLINE)
    corners = np.where(_CORNERS[None], boxes[:, None, 1], boxes[:, None, 0]).reshape(-1, 3)
    xy = corners @ view_projection[:2, :3].T + view_projection[:2, 3]
    return np.r_[xy.min(axis=0), xy.max(axis=0)]
