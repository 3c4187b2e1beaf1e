"""Which lights get shadow maps this frame and where each map looks (docs/lights.md, Shadows):
numpy only, no GL, so the budget, the cascade fit and the map matrices are testable alone.

- A DistantLight gets ``cascades`` orthographic maps fitted to slices of the view frustum
  (the practical split: lambda between logarithmic and uniform), each a box around the
  slice's bounding sphere whose radius is rounded up and whose centre is snapped to whole
  texels in light space, so a moving camera does not make the shadow edges shimmer.
- A light with a ShapingAPI cone narrower than WIDE_CONE, and every rect and disk light, gets
  one perspective map along its direction; sphere and cylinder lights get a cube (six faces
  of a little over 90 degrees, so that filters near a face's edge still find texels).
- The budget keeps the most important lights: distant ones first (by irradiance), then by the
  screen area of the light's range sphere times its peak intensity.

Matrices use the column-vector convention and reversed Z (near 1, far 0), as the camera's."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from usdrender.gpu.shadow_settings import ShadowSettings
from usdrender.scene.lights import light_extent, light_range
from usdrender.scene.types import CYLINDER, DISK, DISTANT, NO_CONE, RECT, SPHERE

ORTHO, PERSPECTIVE, CUBE = 0, 1, 2
WIDE_CONE = math.radians(75.0)  # cones at least this wide, and unshaped rects/disks, use...
HEMISPHERE_HALF_ANGLE = math.radians(75.0)  # ...a perspective map this wide (half angle)
MIN_MAP_SIZE = 64  # the fewest texels per side map_size gives a local light's map
CUBE_OVERLAP_TEXELS = 4.0  # each cube face reaches this many texels past 90 degrees
# (forward, up) of the cube faces, in the order the shader picks them: +X -X +Y -Y +Z -Z
CUBE_FACES = (((1, 0, 0), (0, 1, 0)), ((-1, 0, 0), (0, 1, 0)), ((0, 1, 0), (0, 0, -1)),
              ((0, -1, 0), (0, 0, 1)), ((0, 0, 1), (0, 1, 0)), ((0, 0, -1), (0, 1, 0)))


@dataclass
class ShadowMap:
    """One rendered view: a 2D layer (cascade or perspective map) or one cube face."""

    view_projection: np.ndarray  # (4, 4) world to clip
    right: np.ndarray  # (3,) the map's x axis in world space
    up: np.ndarray  # (3,) the map's y axis
    size: int  # texels per side
    texel: float  # world size of a texel: absolute (ortho) or per unit distance (perspective)
    ortho: bool
    depth_range: float = 0.0  # ortho: the depth the box spans (bounds the blocker search)
    cube: bool = False  # a face of a cube map (the cube array), else a 2D layer
    # what turns a stored window depth z back into a distance (shadow_distance in
    # shaders/common/shadows.glsl): ortho a + b z along the light; perspective a / (z + b)
    # along the map's axis
    depth_to_distance: tuple[float, float] = (0.0, 0.0)


@dataclass
class ShadowedLight:
    """A light with maps: ``index`` into the scene's LightSet, its maps in order (cascades
    near to far, or the six faces), and the size that sets its penumbra: tan of the half
    angle (distant) or world half sizes along the map's axes (the others); ``round`` lights
    filter over a disc, rects over a box; a ``tube`` (a CylinderLight: size its half length
    and radius) over the part of its length that lights each point (shaders/common/shadows.glsl)."""

    index: int
    kind: int  # ORTHO (cascades), PERSPECTIVE or CUBE
    maps: list[ShadowMap]
    size: tuple[float, float]
    round: bool = True
    tube: bool = False

    @property
    def filter(self) -> float:
        """ShadowLight.maps.w: 0 a box, 1 a disc, 2 a tube."""
        return 2.0 if self.tube else float(self.round)


@dataclass
class ShadowPlan:
    lights: list[ShadowedLight] = field(default_factory=list)
    over_budget: int = 0  # shadow-casting lights left unshadowed by the budget
    offscreen: int = 0  # shadow-casting lights whose range misses the view

    @property
    def maps(self) -> int:
        return sum(len(light.maps) for light in self.lights)


def _basis(forward: np.ndarray, hint: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(right, up) perpendicular to ``forward``, right along ``hint`` where it is usable."""
    f = forward / np.linalg.norm(forward)
    if hint is None or np.linalg.norm(np.cross(hint, f)) < 1e-6:
        hint = np.array([0.0, 1.0, 0.0]) if abs(f[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
        hint = np.cross(hint, f)
    right = hint - f * np.dot(hint, f)
    right /= np.linalg.norm(right)
    # the view looks down -Z: back = -forward, and up = back x right keeps it right-handed
    return right, np.cross(-f, right)


def look_along(eye: np.ndarray, forward: np.ndarray, right: np.ndarray, up: np.ndarray) -> np.ndarray:
    """The view matrix of a camera at ``eye`` with that orthonormal frame (it looks down -Z)."""
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = right, up, -forward
    view[:3, 3] = -view[:3, :3] @ eye
    return view


def perspective_depth_to_distance(near: float, far: float) -> tuple[float, float]:
    """(a, b) with distance = a / (z + b) along the axis for ``perspective``'s window depth z:
    z = b (far / d - 1) with b = near / (far - near), a = far b."""
    b = near / (far - near)
    return far * b, b


def perspective(tan_half: float, near: float, far: float) -> np.ndarray:
    """Square reversed-Z perspective (near -> 1, far -> 0) of half-angle atan(tan_half)."""
    s = 1.0 / tan_half
    return np.array([[s, 0, 0, 0], [0, s, 0, 0],
                     [0, 0, near / (far - near), far * near / (far - near)], [0, 0, -1, 0]])


def _corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                     for z in (lo[2], hi[2])], dtype=np.float64)


def cascade_splits(near: float, far: float, count: int, lam: float) -> np.ndarray:
    """View depths bounding ``count`` cascades: the practical split, lam * logarithmic +
    (1 - lam) * uniform (Zhang et al. 2006, as in Microsoft's CSM article)."""
    i = np.arange(count + 1) / count
    return lam * near * (far / near) ** i + (1.0 - lam) * (near + (far - near) * i)


def slice_corners(camera, d0: float, d1: float) -> np.ndarray:
    """The 8 world-space corners of the view frustum between view depths d0 and d1."""
    inv_p = np.linalg.inv(camera.projection)
    ndc = np.array([[x, y, 1.0, 1.0] for x in (-1, 1) for y in (-1, 1)]).T
    p = inv_p @ ndc
    p = (p[:3] / p[3]).T  # points on the near plane, camera space (z = -near)
    ortho = abs(camera.projection[3, 3] - 1.0) < 1e-12
    pts = []
    for d in (d0, d1):
        if ortho:
            q = p.copy()
            q[:, 2] = -d
        else:
            q = p * (d / -p[:, 2:3])
        pts.append(q)
    cam = np.vstack(pts)
    world = np.linalg.inv(camera.view) @ np.hstack([cam, np.ones((8, 1))]).T
    return (world[:3] / world[3]).T


def cascade_maps(direction: np.ndarray, camera, bounds, settings: ShadowSettings) -> list[ShadowMap]:
    """Orthographic maps for a distant light, one per slice of the view (near to far)."""
    lo, hi = (np.asarray(b, dtype=np.float64) for b in bounds)
    scene = _corners(lo, hi)
    d = direction / np.linalg.norm(direction)
    right, up = _basis(d)
    view_depths = -(camera.view[:3, :3] @ scene.T + camera.view[:3, 3:4])[2]
    near = max(camera.near, float(view_depths.min()), 1e-4 * max(float(np.abs(view_depths).max()), 1.0))
    far = min(camera.far, float(view_depths.max()))
    if settings.max_distance > 0.0:
        far = min(far, settings.max_distance)
    far = max(far, near * 1.001)
    splits = cascade_splits(near, far, settings.cascades, settings.split)
    along = scene @ d  # the scene's depth range along the light: every caster is in the box
    d_min, d_max = float(along.min()), float(along.max())
    margin = 1e-3 * max(d_max - d_min, 1e-6)
    d_min, d_max = d_min - margin, d_max + margin
    maps = []
    for a, b in zip(splits[:-1], splits[1:], strict=True):
        corners = slice_corners(camera, float(a), float(b))
        centre = corners.mean(axis=0)
        radius = float(np.linalg.norm(corners - centre, axis=1).max())
        # a radius that only changes in steps, and a centre on whole texels: stable edges
        step = 2.0 ** math.floor(math.log2(max(radius, 1e-9))) / 16.0
        radius = math.ceil(radius / step) * step
        texel = 2.0 * radius / settings.cascade_size
        cx = math.floor(float(centre @ right) / texel) * texel
        cy = math.floor(float(centre @ up) / texel) * texel
        maps.append(_ortho_map(d, right, up, (cx, cy), radius, (d_min, d_max), settings.cascade_size))
    return maps


def _ortho_map(d: np.ndarray, right: np.ndarray, up: np.ndarray, centre: tuple[float, float],
               radius: float, depths: tuple[float, float], size: int) -> ShadowMap:
    """An orthographic map along the light's direction ``d``: a square of half side ``radius``
    around ``centre`` (along right, up), the depths (d_min, d_max) along d."""
    (cx, cy), (d_min, d_max) = centre, depths
    m = np.zeros((4, 4))
    m[0, :3], m[0, 3] = right / radius, -cx / radius
    m[1, :3], m[1, 3] = up / radius, -cy / radius
    # reversed Z: the side facing the light (small d) is window depth 1
    m[2, :3], m[2, 3] = -d / (d_max - d_min), d_max / (d_max - d_min)
    m[3, 3] = 1.0
    return ShadowMap(m, right, up, size, 2.0 * radius / size, True, d_max - d_min,
                     depth_to_distance=(d_max, -(d_max - d_min)))


def receiver_box(camera, bounds, focus=None) -> tuple[np.ndarray, np.ndarray]:
    """The part of the scene's box the camera can see (and of the box ``focus``, if given), on
    a coarse grid so that a camera moving a little keeps it: the box around the view frustum
    (to the scene's far side), grown to multiples of a quarter of its largest side rounded up
    to a power of two, clipped to the scene's box (the scene's box where they miss)."""
    lo, hi = (np.asarray(b, dtype=np.float64) for b in bounds)
    view_depths = -(camera.view[:3, :3] @ _corners(lo, hi).T + camera.view[:3, 3:4])[2]
    far = min(camera.far, float(view_depths.max()))
    if far <= camera.near:
        return lo, hi
    frustum = slice_corners(camera, camera.near, far)
    a, b = np.maximum(lo, frustum.min(axis=0)), np.minimum(hi, frustum.max(axis=0))
    if focus is not None:
        a, b = np.maximum(a, focus[0]), np.minimum(b, focus[1])
    if np.any(b < a):
        return lo, hi
    step = 2.0 ** math.ceil(math.log2(max(float((b - a).max()), 1e-9))) / 4.0
    a, b = np.floor(a / step) * step, np.ceil(b / step) * step
    return np.maximum(lo, a), np.minimum(hi, b)


def flat_boxes(boxes: np.ndarray, flat: float = 0.01) -> np.ndarray:
    """(K,) whether each of the (K, 2, 3) boxes is flat: its smallest side under ``flat`` of
    its largest (a floor, a wall)."""
    sides = boxes[:, 1] - boxes[:, 0]
    return sides.min(axis=1) < flat * sides.max(axis=1)


def solid_reach(boxes: np.ndarray, flat: float = 0.01) -> tuple[np.ndarray, np.ndarray] | None:
    """The box where casters with volume shade the sky of what is near them: the union of the
    (K, 2, 3) world ``boxes`` whose smallest side is at least ``flat`` of their largest, each
    grown by its largest side (a sphere's view factor (r / D)³ from a plane is 4 % at D = 3 r).
    Flat casters (a floor, a wall) leave out: a plane hides the sky only from what lies beyond
    it. None when every caster is flat."""
    solid = ~flat_boxes(boxes, flat)
    largest = (boxes[:, 1] - boxes[:, 0]).max(axis=1)
    if not solid.any():
        return None
    grow = largest[solid, None]
    return (boxes[solid, 0] - grow).min(axis=0), (boxes[solid, 1] + grow).max(axis=0)


def visibility_map(direction: np.ndarray, receivers, bounds, size: int) -> ShadowMap:
    """An orthographic map of the scene seen from ``direction`` (toward the sky, a dome's
    visibility direction): across, it covers the box ``receivers`` (receiver_box: what the
    camera sees) on whole texels; in depth the whole scene, so casters off screen occlude too."""
    lo, hi = (np.asarray(b, dtype=np.float64) for b in bounds)
    d = -np.asarray(direction, dtype=np.float64) / np.linalg.norm(direction)  # the light's travel
    right, up = _basis(d)
    corners = _corners(*receivers)
    x, y = corners @ right, corners @ up
    radius = max(0.5 * float(max(x.max() - x.min(), y.max() - y.min())), 1e-6)
    radius += 2.0 * radius / size  # room for the centre's snap to whole texels
    texel = 2.0 * radius / size
    cx = math.floor(0.5 * float(x.max() + x.min()) / texel) * texel
    cy = math.floor(0.5 * float(y.max() + y.min()) / texel) * texel
    along = _corners(lo, hi) @ d
    margin = 1e-3 * max(float(along.max() - along.min()), 1e-6)
    return _ortho_map(d, right, up, (cx, cy), radius,
                      (float(along.min()) - margin, float(along.max()) + margin), size)


def _local_reach(lights, index: int, bounds, cutoff: float) -> tuple[float, float]:
    """(near, far) of a local light's maps: from a sliver of the scene's size to where the
    light's range or the scene ends."""
    lo, hi = (np.asarray(b, dtype=np.float64) for b in bounds)
    pos = lights.position[index]
    farthest = float(np.linalg.norm(_corners(lo, hi) - pos, axis=1).max())
    extent = float(light_extent(lights.select(np.isin(np.arange(len(lights)), [index])))[0])
    reach = float(light_range((lights.color[index] * lights.radiant[index])[None], cutoff)[0])
    far = max(min(farthest, reach + extent + lights.radius[index]), 1e-3)
    # what lies inside a sphere or cylinder light (its bulb's glass) cannot hide it from itself
    near = max(far * 1e-4, 1e-4, 1.02 * float(lights.radius[index]))
    return near, max(far, 2.0 * near)


def map_size(limit: int, tan_half: float, reach: float, light_position, camera,
             height: int) -> int:
    """Texels per side that a local light's map needs, up to ``limit``: a texel at the map's
    reach (the farthest a receiver can be from the light) no wider than a pixel of a
    ``height``-pixel view at the nearest such a receiver can be to the camera, rounded up to a
    power of two. A light whose range the camera is inside, or ``height`` 0, gets ``limit``;
    a far light whose range covers a few pixels gets a map of as few texels (MIN_MAP_SIZE)."""
    if height <= 0:
        return limit
    pixel = 2.0 / (float(camera.projection[1, 1]) * height)  # per unit depth, or world (ortho)
    if abs(camera.projection[3, 3] - 1.0) > 1e-12:
        gap = float(np.linalg.norm(np.asarray(camera.position) - light_position)) - reach
        if gap <= max(camera.near, 1e-9):
            return limit
        pixel *= gap
    need = 2.0 * tan_half * reach / pixel
    return int(min(limit, max(2 ** math.ceil(math.log2(max(need, 1.0))), MIN_MAP_SIZE)))


def local_maps(lights, index: int, bounds, settings: ShadowSettings,
               cutoff: float, camera=None, height: int = 0) -> tuple[int, list[ShadowMap]]:
    """A perspective map (cones, rects, disks) or the six cube faces (sphere, cylinder), each
    sized to the ``height``-pixel view of ``camera`` (map_size; 0: the settings' sizes)."""
    kind = int(lights.kind[index])
    pos = lights.position[index]
    near, far = _local_reach(lights, index, bounds, cutoff)
    linear = perspective_depth_to_distance(near, far)
    cone = float(lights.cone[index, 0])
    if (cone < WIDE_CONE) or kind in (RECT, DISK):
        half = min(cone * 1.05 + 1e-3, HEMISPHERE_HALF_ANGLE) if cone < NO_CONE else HEMISPHERE_HALF_ANGLE
        tan_half = math.tan(half)
        forward = lights.direction[index] / np.linalg.norm(lights.direction[index])
        right, up = _basis(forward, lights.axis_u[index])
        vp = perspective(tan_half, near, far) @ look_along(pos, forward, right, up)
        size = map_size(settings.local_size, tan_half, far, pos, camera, height)
        return PERSPECTIVE, [ShadowMap(vp, right, up, size, 2.0 * tan_half / size, False,
                                       depth_to_distance=linear)]
    size = map_size(settings.cube_size, 1.0, far, pos, camera, height)
    tan_half = 1.0 + 2.0 * CUBE_OVERLAP_TEXELS / size
    maps = []
    for forward, up_hint in CUBE_FACES:
        f = np.asarray(forward, dtype=np.float64)
        up = np.asarray(up_hint, dtype=np.float64)
        right = np.cross(f, up)
        vp = perspective(tan_half, near, far) @ look_along(pos, f, right, up)
        maps.append(ShadowMap(vp, right, up, size, 2.0 * tan_half / size, False, cube=True,
                              depth_to_distance=linear))
    return CUBE, maps


def importance(lights, camera, aspect: float, cutoff: float) -> np.ndarray:
    """Screen-space importance of each local light: the fraction of the screen its range
    sphere covers (1 with the camera inside it, 0 off screen) times its peak intensity."""
    n = len(lights)
    if n == 0:
        return np.zeros(0)
    intensity = lights.color * lights.radiant[:, None]
    radius = light_range(intensity, cutoff) + light_extent(lights) + lights.radius
    centre = np.hstack([lights.position, np.ones((n, 1))]) @ camera.view.T
    depth = -centre[:, 2]
    clip = centre @ camera.projection.T
    w = np.where(np.abs(clip[:, 3]) > 1e-12, clip[:, 3], 1e-12)
    x, y = clip[:, 0] / w * aspect, clip[:, 1] / w  # x scaled by the aspect: circles stay round
    ortho = abs(camera.projection[3, 3] - 1.0) < 1e-12
    r_ndc = radius * camera.projection[1, 1] / (1.0 if ortho else np.maximum(depth, 1e-9))
    visible = (np.abs(x) - r_ndc < aspect) & (np.abs(y) - r_ndc < 1.0) & (depth + radius > 0)
    area = np.minimum(np.pi * r_ndc**2 / (4.0 * aspect), 1.0)
    # a range sphere reaching the camera's plane may cover any part of the screen: all of it
    crossing = (depth < radius) & ~ortho
    area = np.where(crossing, 1.0, np.where(visible, area, 0.0))
    return area * intensity.max(axis=1)


def plan_shadows(lights, camera, bounds, settings: ShadowSettings, aspect: float,
                 cutoff: float, casts: np.ndarray | None = None, height: int = 0) -> ShadowPlan:
    """The lights to shadow this frame, by importance within the budget, and their maps.
    ``casts``: which lights may cast (default: those with shadow:enable and any light)."""
    plan = ShadowPlan()
    n = len(lights)
    if not settings.enable or n == 0:
        return plan
    emits = (lights.radiant > 0.0) & (lights.color.max(axis=1) > 0.0)
    casting = (lights.shadow_enable > 0.0) & emits if casts is None else casts & emits
    distant = casting & (lights.kind == DISTANT)
    local = casting & (lights.kind != DISTANT)
    score = importance(lights, camera, aspect, cutoff)
    plan.offscreen = int(np.count_nonzero(local & (score <= 0.0)))
    local &= score > 0.0
    # distant lights first (brightest first), then local lights by importance (stable sorts)
    d, loc = np.flatnonzero(distant), np.flatnonzero(local)
    brightness = lights.radiant[d] * lights.color[d].max(axis=1)
    order = np.concatenate([d[np.argsort(-brightness, kind="stable")],
                            loc[np.argsort(-score[loc], kind="stable")]])
    chosen, plan.over_budget = order[: settings.budget], max(len(order) - settings.budget, 0)
    for i in chosen:
        i = int(i)
        kind = int(lights.kind[i])
        if kind == DISTANT:
            maps = cascade_maps(lights.direction[i], camera, bounds, settings)
            plan.lights.append(ShadowedLight(i, ORTHO, maps, (math.tan(lights.angle[i]),) * 2))
            continue
        map_kind, maps = local_maps(lights, i, bounds, settings, cutoff, camera, height)
        u, v = (float(np.linalg.norm(a)) for a in (lights.axis_u[i], lights.axis_v[i]))
        if kind == RECT and map_kind == PERSPECTIVE:
            plan.lights.append(ShadowedLight(i, map_kind, maps, (u, v), round=False))
            continue
        if kind == CYLINDER:
            plan.lights.append(ShadowedLight(i, map_kind, maps, (u, float(lights.radius[i])), tube=True))
            continue
        radius = {SPHERE: float(lights.radius[i]), DISK: max(u, v)}.get(kind, math.sqrt(u * v))
        plan.lights.append(ShadowedLight(i, map_kind, maps, (radius, radius)))
    return plan
