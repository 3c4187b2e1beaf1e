"""Which casters a dome direction's outline holds (usdrender/gpu/dome_casters.py): a floor under
the scene hides no sky above its plane, a caster below every receiver along a direction none
toward it, and the outline is where the kept boxes fall on the map."""

import numpy as np

from usdrender.gpu.dome_casters import EMPTY_OUTLINE, casting, outline
from usdrender.gpu.shadow_plan import visibility_map

FLOOR = np.array([[-10.0, 0.0, -10.0], [10.0, 0.0, 10.0]])
BALL = np.array([[-1.0, 0.0, -1.0], [1.0, 2.0, 1.0]])
SCENE = (np.array([-10.0, 0.0, -10.0]), np.array([10.0, 2.0, 10.0]))


def test_a_floor_under_the_scene_casts_only_downwards():
    boxes = np.stack([FLOOR, BALL])
    up = np.array([0.3, 0.9, 0.1]) / np.linalg.norm([0.3, 0.9, 0.1])
    assert casting(boxes, up, SCENE).tolist() == [False, True]
    # from below the floor hides what stands on it (a ball's lower half)
    assert casting(boxes, -up, SCENE).tolist() == [True, True]
    # a ball below every receiver along the direction: nothing above it to shade
    high = (np.array([-10.0, 5.0, -10.0]), np.array([10.0, 8.0, 10.0]))
    assert casting(boxes, np.array([0.0, 1.0, 0.0]), high).tolist() == [False, False]


def test_outline_is_where_the_boxes_fall_on_the_map():
    d = np.array([0.0, 1.0, 0.0])
    view = visibility_map(d, SCENE, SCENE, 64)
    rect = outline(BALL[None], view.view_projection)
    # the ball's box seen from above: its x and z extents on the map's two axes
    corners = np.array([[x, 1.0, z, 1.0] for x in (-1, 1) for z in (-1, 1)]) @ view.view_projection[:2].T
    np.testing.assert_allclose(rect, np.r_[corners.min(axis=0), corners.max(axis=0)], atol=1e-9)
    assert np.all(np.abs(rect) < 0.2)  # a tenth of the 20-unit scene
    assert tuple(outline(BALL[:0].reshape(0, 2, 3), view.view_projection)) == EMPTY_OUTLINE
