"""Which shadow casters each shadow map can see: every map draws only the instances whose world
bounds reach its frustum.

A cube map's face sees a sixth of the directions around its light, and a cascade the slice of
the view it covers, so most casters miss most maps; drawing every caster into every layer made
the maps cost more than the G-buffer pass on scenes of many lights. Bounds are per instance of
each indirect command (a mesh group), computed once per scene upload; a map's visible
instances become runs of consecutive instances, one indirect command each. Commands with very
many instances are tested by the union of their instances' bounds instead, so the test stays
cheap. The test is against the frustum's four side planes only: a caster between the light and
the map's near plane, or beyond its far plane, is still drawn (it may cast into the map)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_UNIT_CORNERS = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], np.float64)
PER_INSTANCE_LIMIT = 50_000  # instances tested one by one, over all commands; past it, unions


@dataclass
class CasterBounds:
    """Boxes to test, each covering ``count`` consecutive instances of one command."""

    boxes: np.ndarray  # (K, 2, 3) world-space min, max
    command: np.ndarray  # (K,) row of the caster commands
    first: np.ndarray  # (K,) first instance, counted from the command's baseInstance
    count: np.ndarray  # (K,) instances covered


def _instance_boxes(mesh) -> np.ndarray:
    """(instances, 2, 3) world box of every instance of ``mesh``."""
    lo, hi = mesh.positions.min(axis=0), mesh.positions.max(axis=0)
    corners = np.hstack([lo + _UNIT_CORNERS * (hi - lo), np.ones((8, 1))])
    world = np.einsum("ci,nij->ncj", corners, mesh.instances)[..., :3]  # USD row vectors
    return np.stack([world.min(axis=1), world.max(axis=1)], axis=1)


def caster_bounds(meshes, owners: list[tuple[int, int]]) -> CasterBounds:
    """The boxes of the casters' commands (``owners``: each command's mesh and group; all
    groups of a mesh share its boxes)."""
    total = sum(meshes[m].instances.shape[0] for m, _ in owners)
    per_instance = total <= PER_INSTANCE_LIMIT
    boxes, command, first, count = [], [], [], []
    cache: dict[int, np.ndarray] = {}
    for c, (m, _group) in enumerate(owners):
        if m not in cache:
            cache[m] = _instance_boxes(meshes[m])
        b = cache[m]
        n = b.shape[0]
        if per_instance or n == 1:
            boxes.append(b)
            first.append(np.arange(n))
            count.append(np.ones(n, np.int64))
            command.append(np.full(n, c))
        else:
            boxes.append(np.stack([b[:, 0].min(axis=0), b[:, 1].max(axis=0)])[None])
            first.append(np.zeros(1, np.int64))
            count.append(np.full(1, n))
            command.append(np.full(1, c))
    if not boxes:
        empty = np.zeros(0, np.int64)
        return CasterBounds(np.zeros((0, 2, 3)), empty, empty, empty)
    return CasterBounds(np.concatenate(boxes), np.concatenate(command), np.concatenate(first),
                        np.concatenate(count))


def in_frustum(boxes: np.ndarray, view_projection: np.ndarray) -> np.ndarray:
    """(K,) whether each box reaches the side planes' frustum of ``view_projection`` (column
    vectors: clip = VP @ p). A box is out when all its corners are outside one plane."""
    lo, hi = boxes[:, 0], boxes[:, 1]
    corners = lo[:, None, :] + _UNIT_CORNERS[None] * (hi - lo)[:, None, :]
    clip = np.einsum("ij,ncj->nci", view_projection[:, :3], corners) + view_projection[:, 3]
    w = clip[..., 3]
    outside = np.zeros(len(boxes), bool)
    for axis in (0, 1):
        outside |= (w + clip[..., axis] < 0).all(axis=1)  # left / bottom
        outside |= (w - clip[..., axis] < 0).all(axis=1)  # right / top
    return ~outside


def visible_commands(rows: np.ndarray, bounds: CasterBounds, view_projection: np.ndarray) -> np.ndarray:
    """The indirect commands (count, instanceCount, firstIndex, baseVertex, baseInstance)
    that draw the instances of ``rows`` a map sees."""
    return instance_runs(rows, bounds, in_frustum(bounds.boxes, view_projection))


def instance_runs(rows: np.ndarray, bounds: CasterBounds, keep: np.ndarray) -> np.ndarray:
    """The commands that draw the instances of the boxes ``keep`` marks: one per run of
    consecutive instances of a command."""
    seen = np.flatnonzero(keep)
    if seen.size == 0:
        return rows[:0]
    command, first, count = bounds.command[seen], bounds.first[seen], bounds.count[seen]
    # a run starts where the command changes or the previous box's instances do not continue
    starts = np.ones(seen.size, bool)
    starts[1:] = (command[1:] != command[:-1]) | (first[1:] != first[:-1] + count[:-1])
    run = np.cumsum(starts) - 1
    head = np.flatnonzero(starts)
    out = rows[command[head]].copy()
    out[:, 1] = np.bincount(run, weights=count).astype(np.uint32)
    out[:, 4] += first[head].astype(np.uint32)
    return out
