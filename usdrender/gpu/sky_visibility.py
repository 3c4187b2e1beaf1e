"""What the sky a point sees, in numpy, from depth maps of the scene seen along directions over
the sky (docs/lights.md, "The domes' bounce"): the domes' bounce weighs each surfel's sky by
it. The maps are the dome occlusion's (gpu/dome_visibility.py: importance-sampled, weighted,
near and far cascades), read back once per rendering, so the sky is drawn once per frame for
both; without them (occlusion off) the indirect light draws a few coarse maps of its own
(``own_sky_maps``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdrender.gpu.depth import read_depth_array
from usdrender.gpu.shadow_plan import ShadowMap, visibility_map
from usdrender.scene.dome_directions import fibonacci_sphere

OWN_DIRECTIONS, OWN_MAP = 24, 32  # the indirect light's own maps: Fibonacci directions, texels
NEAR_REACH = 0.9  # of a near cascade's map, as common/dome_visibility.glsl reads it
MAX_SLOPE = 3.0  # the receiver's slope the depth test allows for, in texels per texel


@dataclass(frozen=True)
class SkyMaps:
    """Depth maps along ``directions`` (K, 3), toward the sky, with ``weights`` (K,) (the
    dome's luminance over the directions' density; 1 for uniform ones): ``cascades`` lists
    per cascade, nearest first, the K views (orthographic, reversed Z), and ``depths`` holds
    their window depths, cascade by cascade, (C K, size, size)."""

    directions: np.ndarray
    weights: np.ndarray
    cascades: tuple[tuple[ShadowMap, ...], ...]
    depths: np.ndarray

    def reach(self, cascade: int) -> float:
        """How far into a map (its normalized coordinates) a point is read there."""
        return NEAR_REACH if cascade < len(self.cascades) - 1 else 1.0


def _lit_in(view: ShadowMap, depths: np.ndarray, points: np.ndarray, slope: np.ndarray,
            reach: float) -> tuple[np.ndarray, np.ndarray]:
    """(inside, lit) for the (S, 4) homogeneous ``points`` in one map: inside its ``reach``;
    lit where its texel holds nothing or a surface no higher toward the sky than the point,
    within a texel and the receiver's ``slope``."""
    clip = points @ view.view_projection[:3].T
    inside = np.all(np.abs(clip[:, :2]) <= reach, axis=1)
    size = depths.shape[-1]
    ij = np.clip(((clip[:, :2] + 1.0) * 0.5 * size).astype(np.int64), 0, size - 1)
    caster = depths[ij[:, 1], ij[:, 0]]
    # reversed Z: a larger window depth is nearer the sky; the empty far plane is 0
    above = (caster - clip[:, 2]) * view.depth_range
    return inside, above < view.texel * (1.0 + slope)


def sky_fraction(position: np.ndarray, normal: np.ndarray, sky: SkyMaps) -> np.ndarray:
    """(S,) the share of the cosine- and weight-weighted sky over each point's hemisphere
    (``position``, ``normal``: (S, 3)) that it sees: per direction the nearest cascade whose
    map holds the point. Directions whose maps all miss it are left out of the sum; a point
    no map holds along any direction it faces sees all of it (the maps cover what the camera
    sees; off it, the open sky is the likelier answer)."""
    points = np.c_[position, np.ones(len(position))]
    seen = np.zeros(len(position))
    total = np.zeros(len(position))
    count = len(sky.directions)
    for k, (direction, weight) in enumerate(zip(sky.directions, sky.weights, strict=True)):
        cos = normal @ direction
        facing = np.maximum(cos, 0.0) * weight
        slope = np.minimum(np.sqrt(np.maximum(1.0 - cos**2, 0.0)) / np.maximum(cos, 1e-3), MAX_SLOPE)
        known = np.zeros(len(position), bool)
        lit = np.zeros(len(position), bool)
        for c, views in enumerate(sky.cascades):
            inside, here = _lit_in(views[k], sky.depths[c * count + k], points, slope, sky.reach(c))
            take = inside & ~known
            lit[take] = here[take]
            known |= take
        seen += facing * (known & lit)
        total += facing * known
    return np.where(total > 0.0, seen / np.maximum(total, 1e-30), 1.0)


def own_sky_maps(context, layers, transparent_opaque: bool) -> SkyMaps:
    """The indirect light's own maps where the dome occlusion's are not wired: OWN_DIRECTIONS
    uniform directions, an OWN_MAP² depth-only map each over the whole scene, drawn into
    ``layers`` (a DepthLayers)."""
    bounds = context.scene.scene.bounds
    directions = fibonacci_sphere(OWN_DIRECTIONS)
    views = tuple(visibility_map(d, bounds, bounds, OWN_MAP) for d in directions)
    array = layers.array("sky", OWN_MAP, len(views))
    layers.render(context, [(v, array, i) for i, v in enumerate(views)], transparent_opaque)
    return SkyMaps(directions, np.ones(len(directions)), (views,), read_depth_array(array))
