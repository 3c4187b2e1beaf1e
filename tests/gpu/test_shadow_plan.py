"""Shadow-map planning without GL (gpu/shadow_plan.py): the window depth a map stores turns back
into the distance it replaced, and local maps are sized to what their light covers on screen."""

import math

import numpy as np

from usdrender.gpu.shadow_plan import (
    MIN_MAP_SIZE,
    ShadowSettings,
    cascade_maps,
    map_size,
    perspective,
    perspective_depth_to_distance,
)
from usdrender.scene.camera import CameraData, projection_matrix, view_matrix
from usdrender.scene.types import Camera


def _camera(height: float = 2.0, depth: float = 10.0) -> CameraData:
    world = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0.0, height, depth, 1.0]])
    cam = Camera("/Cam", world, near=0.1, far=1000.0)
    return CameraData(view_matrix(cam), projection_matrix(cam, 16 / 9), world[3, :3], 0.1, 1000.0)


def _window_depth(view_projection: np.ndarray, points: np.ndarray) -> np.ndarray:
    clip = np.hstack([points, np.ones((len(points), 1))]) @ view_projection.T
    return clip[:, 2] / clip[:, 3]  # glClipControl ZERO_TO_ONE: window depth is NDC z


def test_perspective_window_depth_turns_back_into_the_distance_along_the_axis():
    near, far = 0.05, 40.0
    a, b = perspective_depth_to_distance(near, far)
    d = np.geomspace(near, far, 50)
    points = np.stack([0.3 * d, -0.2 * d, -d], axis=1)  # off the axis: the depth is along it
    z = _window_depth(perspective(1.0, near, far), points)
    np.testing.assert_allclose(z[[0, -1]], [1.0, 0.0], atol=1e-12)  # reversed Z
    np.testing.assert_allclose(a / (z + b), d, rtol=1e-9)


def test_cascade_window_depth_turns_back_into_the_distance_along_the_light():
    direction = np.array([0.3, -0.8, 0.2]) / np.linalg.norm([0.3, -0.8, 0.2])
    bounds = (np.array([-10.0, 0.0, -10.0]), np.array([10.0, 3.0, 10.0]))
    rng = np.random.default_rng(1)
    points = rng.uniform(bounds[0], bounds[1], (100, 3))
    for m in cascade_maps(direction, _camera(), bounds, ShadowSettings(cascade_size=256)):
        a, b = m.depth_to_distance
        z = _window_depth(m.view_projection, points)
        assert ((z >= 0.0) & (z <= 1.0)).all()  # the box holds the whole scene along the light
        np.testing.assert_allclose(a + b * z, points @ direction, atol=1e-9)


def test_a_far_lights_map_is_as_fine_as_the_pixels_its_range_covers():
    camera, height = _camera(), 1080
    pixel = 2.0 / (camera.projection[1, 1] * height)  # a pixel's width per unit of distance
    reach = 2.0
    for distance in (60.0, 200.0, 2000.0):
        light = camera.position + np.array([0.0, 0.0, -distance])
        size = map_size(2048, 1.0, reach, light, camera, height)
        gap = distance - reach  # the nearest a receiver in range is to the camera
        assert 2.0 * reach / size <= pixel * gap  # a texel at the reach no wider than a pixel
        assert size == MIN_MAP_SIZE or 2.0 * reach / (size / 2) > pixel * gap  # and no finer
        assert size < 2048
    assert map_size(2048, 1.0, reach, camera.position + np.array([0.0, 0.0, -2000.0]), camera,
                    height) == MIN_MAP_SIZE
    # the camera inside the light's range, or no view size: the settings' size
    assert map_size(512, 1.0, reach, camera.position + np.array([0.0, 1.0, 0.0]), camera, height) == 512
    assert map_size(512, 1.0, reach, camera.position + np.array([0.0, 0.0, -60.0]), camera, 0) == 512
    assert math.log2(map_size(4096, 0.5, reach, camera.position + np.array([0, 0, -30.0]), camera,
                              height)).is_integer()


def test_dome_visibility_maps_cover_what_the_camera_sees_and_the_whole_scene_in_depth():
    """A visibility direction's map: every corner of the receivers' box lands inside it across,
    every corner of the scene inside its depth range (casters off screen count), and a camera
    moving a little keeps the receivers' box (the maps are not made again)."""
    from usdrender.gpu.shadow_plan import receiver_box, visibility_map
    from usdrender.scene.dome_directions import fibonacci_sphere

    bounds = (np.array([-50.0, 0.0, -50.0]), np.array([50.0, 4.0, 50.0]))
    camera = _camera()
    receivers = receiver_box(camera, bounds)
    assert np.all(receivers[0] >= bounds[0]) and np.all(receivers[1] <= bounds[1])
    assert np.all(receiver_box(_camera(height=2.05, depth=10.1), bounds)[0] == receivers[0])
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)])
    for direction in fibonacci_sphere(16):
        m = visibility_map(direction, receivers, bounds, 256)
        box = np.where(corners, receivers[1], receivers[0])
        clip = np.hstack([box, np.ones((8, 1))]) @ m.view_projection.T
        assert np.abs(clip[:, :2]).max() <= 1.0
        scene = np.where(corners, bounds[1], bounds[0])
        depth = _window_depth(m.view_projection, scene)
        assert depth.min() >= 0.0 and depth.max() <= 1.0
        # reversed Z: the corner farthest toward the sky is nearest the light (depth 1)
        assert np.argmax(depth) == np.argmax(scene @ direction)


def test_solid_reach_leaves_flat_casters_out_and_grows_by_each_size():
    """The dome's near cascade: around the casters with volume, each grown by its largest
    side; a floor and a wall (flat boxes) count for nothing, alone or beside them."""
    from usdrender.gpu.shadow_plan import receiver_box, solid_reach

    floor = [[-40.0, 0.0, -40.0], [40.0, 0.0, 40.0]]
    wall = [[-40.0, 0.0, -40.0], [40.0, 10.0, -40.0]]
    ball = [[-1.0, 0.0, -1.0], [1.0, 2.0, 1.0]]
    block = [[3.0, 0.0, 0.0], [3.5, 0.5, 0.5]]
    assert solid_reach(np.array([floor, wall])) is None
    lo, hi = solid_reach(np.array([floor, ball, wall, block]))
    np.testing.assert_allclose(lo, [-3.0, -2.0, -3.0])
    np.testing.assert_allclose(hi, [4.0, 4.0, 3.0])
    # the receivers' box within it: far smaller than the whole view over the floor
    bounds = (np.array([-40.0, 0.0, -40.0]), np.array([40.0, 10.0, 40.0]))
    near = receiver_box(_camera(), bounds, (lo, hi))
    whole = receiver_box(_camera(), bounds)
    assert np.all(near[0] >= whole[0]) and np.all(near[1] <= whole[1])
    assert (near[1] - near[0]).max() <= 0.25 * (whole[1] - whole[0]).max()
