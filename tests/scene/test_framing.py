"""A stage without a camera is framed once for a frame range: by the union of its bounds over
the range, with a margin, so the view does not jump and nothing touches the frame's edge."""

import numpy as np
import pytest
from helpers.stages import write_stage

from usdrender.output.images import channels_by_name
from usdrender.scene.camera import FRAMING_MARGIN, framing_camera, projection_matrix, view_matrix

pytestmark = pytest.mark.gl

MOVING = '''
def Sphere "Ball" {
    double radius = 0.5
    double3 xformOp:translate.timeSamples = {1: (-3, 0, 0), 4: (3, 1, -2)}
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Cube "Still" {
    double size = 1
}
'''


def test_moving_camera_less_stage_is_framed_the_same_in_every_frame(render_to, stage_dir):
    out, manifest = render_to(write_stage(stage_dir, MOVING), frames="1:4", resolution="64x40",
                              pipeline="deferred_basic")
    views = [np.array(f["camera"]["world_to_camera"]) for f in manifest["frames"]]
    assert len(views) == 4
    for view in views[1:]:
        np.testing.assert_array_equal(view, views[0])
    for frame in range(1, 5):
        covered = channels_by_name(out / f"beauty.{frame:04d}.exr", ("A",))[..., 0] > 0
        assert covered.sum() > 20
        # nothing touches the edge, in the frames where the ball is at either end
        assert not (covered[0].any() or covered[-1].any() or covered[:, 0].any() or
                    covered[:, -1].any())


@pytest.mark.parametrize("up", ["Y", "Z"])
@pytest.mark.parametrize("aspect", [1.0, 1.37, 2.4])
def test_framing_keeps_the_margin_at_any_aspect(up, aspect):
    lo, hi = np.array([-1.0, 2.0, -3.0]), np.array([4.0, 5.0, 1.0])
    cam = framing_camera(lo, hi, up)
    vp = projection_matrix(cam, aspect) @ view_matrix(cam)
    corners = np.array([[x, y, z, 1] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    clip = corners @ vp.T
    ndc = np.abs(clip[:, :2] / clip[:, 3:])
    assert ndc.max() <= 1.0 - FRAMING_MARGIN + 1e-9
    # and no looser than needed: one side of the box meets the margin at the default aspect
    if aspect == 1.37:
        assert ndc.max() > 1.0 - FRAMING_MARGIN - 0.01
