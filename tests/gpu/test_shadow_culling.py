"""Shadow-caster culling (gpu/shadow_culling.py) against frusta whose sides are known."""

import numpy as np

from usdrender.gpu.shadow_culling import caster_bounds, in_frustum, instance_runs, visible_commands
from usdrender.scene.types import Group, Mesh


def _perspective_down_minus_z() -> np.ndarray:
    """A 90-degree frustum at the origin looking down -z (column vectors): inside where
    |x| < -z and |y| < -z."""
    near, far = 0.1, 100.0
    return np.array([[1, 0, 0, 0], [0, 1, 0, 0],
                     [0, 0, (far + near) / (near - far), 2 * far * near / (near - far)],
                     [0, 0, -1, 0]], float)


def _box(lo, hi):
    return np.array([[lo, hi]], float)


def test_boxes_inside_beside_and_behind_a_perspective_frustum():
    vp = _perspective_down_minus_z()
    cases = {
        ((-0.5, -0.5, -3), (0.5, 0.5, -2)): True,   # straight ahead
        ((2.5, -0.5, -2), (3.5, 0.5, -1)): False,   # right of the 45-degree side
        ((-0.5, -0.5, 1), (0.5, 0.5, 2)): False,    # behind the light
        ((1.5, -0.5, -2.2), (3.0, 0.5, -1.8)): True,  # straddles the right side
        ((-9, -9, -0.05), (9, 9, 0.05)): True,      # a floor through the apex: reaches every face
    }
    bounds = np.concatenate([_box(lo, hi) for lo, hi in cases])
    assert in_frustum(bounds, vp).tolist() == list(cases.values())


def test_orthographic_maps_keep_casters_beyond_near_and_far():
    """A cascade's side planes only: what lies before its near plane still casts into it."""
    vp = np.diag([0.5, 0.5, -0.1, 1.0])  # x, y in [-2, 2]
    bounds = np.concatenate([_box((-1, -1, 50), (1, 1, 60)), _box((3, -1, 0), (4, 1, 1))])
    assert in_frustum(bounds, vp).tolist() == [True, False]


def _mesh(offsets) -> Mesh:
    """A unit-box mesh drawn at each x offset (USD row vectors: translation in the last row)."""
    positions = np.array([[0, 0, 0], [1, 1, 1]], np.float32)
    instances = np.stack([np.eye(4)] * len(offsets))
    instances[:, 3, 0] = offsets
    return Mesh("/M", positions, positions, np.zeros((2, 2), np.float32),
                np.zeros((2, 4), np.float32), np.zeros((0, 3), np.uint32), instances,
                (Group(0, 0, 0),))


def test_visible_instances_become_runs_of_consecutive_instances():
    """Unit boxes at x = 0..9, instances of one command whose baseInstance is 100: a map
    seeing x in [-1.5, 1.5] draws instances 0-1, one seeing [5.5, 7.5] instances 5-7, and
    both in one map two runs."""
    mesh = _mesh(np.arange(10.0))
    bounds = caster_bounds([mesh], [(0, 0)])
    assert bounds.boxes.shape == (10, 2, 3)
    np.testing.assert_allclose(bounds.boxes[3], [[3, 0, 0], [4, 1, 1]])
    row = np.array([[36, 10, 0, 0, 100]], np.uint32)
    left = np.diag([1 / 1.5, 1 / 1.5, -0.1, 1.0])
    right = np.diag([1.0, 1.0, -0.1, 1.0])
    right[0, 3] = -6.5
    assert visible_commands(row, bounds, left).tolist() == [[36, 2, 0, 0, 100]]
    assert visible_commands(row, bounds, right).tolist() == [[36, 3, 0, 0, 105]]
    keep = np.zeros(10, bool)
    keep[[0, 1, 5, 6, 7]] = True
    both = instance_runs(row, bounds, keep)
    assert both.tolist() == [[36, 2, 0, 0, 100], [36, 3, 0, 0, 105]]


def test_commands_of_very_many_instances_are_tested_by_their_union(monkeypatch):
    import usdrender.gpu.shadow_culling as culling

    monkeypatch.setattr(culling, "PER_INSTANCE_LIMIT", 5)
    bounds = caster_bounds([_mesh(np.arange(10.0))], [(0, 0)])
    assert bounds.boxes.shape == (1, 2, 3) and bounds.count.tolist() == [10]
    np.testing.assert_allclose(bounds.boxes[0], [[0, 0, 0], [10, 1, 1]])
