"""The motion pass: motion vectors against the analytic screen-space motion of each pixel's own
surface point (its world position from position.exr, moved as the stage moves it, projected
by the camera at both times), static and empty pixels exactly 0, and the pass culled (the
scene read at no other time) unless motion is asked for."""

from __future__ import annotations

import json

import numpy as np
import OpenImageIO as oiio
import pytest

SIZE = 48
FOCAL, APERTURE = 50.0, 24.0  # the camera's: 2 f / aperture is NDC per unit of x / depth
TCPS = 24.0
# gbuffer and motion only: nothing shades, so the renders cost little
PIPELINE = "version: 1\nssaa: {ssaa}\npasses:\n  - gbuffer: {{}}\n  - motion: {{}}\naovs: {aovs}\n"


def camera(translate: str, shutter: str = "", rotate: str = "") -> str:
    ops = '["xformOp:translate", "xformOp:rotateY"]' if rotate else '["xformOp:translate"]'
    return f'''
def Camera "Cam" {{
    float focalLength = {FOCAL}
    float horizontalAperture = {APERTURE}
    float verticalAperture = {APERTURE}
    float2 clippingRange = (1, 100)
    {shutter}
    double3 xformOp:translate{translate}
    {rotate}
    uniform token[] xformOpOrder = {ops}
}}
'''


def quad(name: str, x0: float, y0: float, side: float, points: str = "", extra: str = "") -> str:
    corners = f"[({x0}, {y0}, 0), ({x0 + side}, {y0}, 0), ({x0 + side}, {y0 + side}, 0), " \
              f"({x0}, {y0 + side}, 0)]"
    return f'''
def Mesh "{name}" {{
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points{points or " = " + corners}
    {extra}
}}
'''


# Ball: translated to (1, 0.4, -1) by t = 1.5 and still after: over the camera's shutter of half
# a frame it moves (2, 0.8, -2) per frame. Sheet: its points move (0.6, 0, 0) per frame.
# Field: PointInstancer boxes with velocities of 1 and 0.5 units per frame (at 24 time codes per
# second) and one turning 90 degrees a frame about +z (2160 degrees a second), halved by
# motion:blurScale. Cube: static. Growing: its topology changes by t = 1.5.
MOVING = f'''
def Sphere "Ball" {{
    double radius = 1.2
    double3 xformOp:translate.timeSamples = {{ 1: (0, 0, 0), 1.5: (1, 0.4, -1), 2: (1, 0.4, -1) }}
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
{quad("Sheet", 2.4, 2.4, 1.6, ".timeSamples = { 1: [(2.4, 2.4, 0), (4, 2.4, 0), (4, 4, 0), (2.4, 4, 0)], "
      "2: [(3, 2.4, 0), (4.6, 2.4, 0), (4.6, 4, 0), (3, 4, 0)] }")}
def Cube "Still" {{
    double size = 1.2
    double3 xformOp:translate = (-3.4, 3.4, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
def Mesh "Growing" {{
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts.timeSamples = {{ 1: [4], 1.5: [5] }}
    int[] faceVertexIndices.timeSamples = {{ 1: [0, 1, 2, 3], 1.5: [0, 1, 2, 3, 4] }}
    point3f[] points.timeSamples = {{ 1: [(-4, -1, 0), (-2.6, -1, 0), (-2.6, 0.4, 0), (-4, 0.4, 0)],
        1.5: [(-4, -1, 0), (-2.6, -1, 0), (-2.6, 0.4, 0), (-3.3, 0.8, 0), (-4, 0.4, 0)] }}
}}
def PointInstancer "Field" (prepend apiSchemas = ["MotionAPI"]) {{
    float motion:blurScale = 0.5
    rel prototypes = [</Field/Box>]
    int[] protoIndices = [0, 0, 0]
    point3f[] positions.timeSamples = {{ 1: [(-1.5, -3.4, 0), (1.5, -3.4, 0), (3.6, -3.4, 0)] }}
    vector3f[] velocities.timeSamples = {{ 1: [(24, 0, 0), (0, 12, 0), (0, 0, 0)] }}
    quath[] orientations.timeSamples = {{ 1: [(1, 0, 0, 0), (1, 0, 0, 0), (1, 0, 0, 0)] }}
    vector3f[] angularVelocities.timeSamples = {{ 1: [(0, 0, 0), (0, 0, 0), (0, 0, 2160)] }}
    def Cube "Box" {{
        double size = 1
    }}
}}
'''


def write(folder, body: str, metadata: str = ""):
    path = folder / "stage.usda"
    path.write_text(f'#usda 1.0\n(\n    upAxis = "Y"\n    timeCodesPerSecond = {TCPS:g}\n'
                    f"{metadata})\n{body}")
    return path


def project(points: np.ndarray, cam_world: np.ndarray) -> np.ndarray:
    """Pixels (x right, y up, from the image's centre) of world points through a camera with
    world matrix ``cam_world`` (row vectors), as a pinhole of this focal length and aperture."""
    homogeneous = np.concatenate([points, np.ones(points.shape[:-1] + (1,))], -1)
    local = homogeneous @ np.linalg.inv(cam_world)
    ndc = local[..., :2] / -local[..., 2:3] * (2.0 * FOCAL / APERTURE)
    return ndc * (SIZE / 2.0)


def turn_z(centre, degrees: float):
    """Points turned by ``degrees`` about +z (counter-clockwise seen from +z) through ``centre``."""
    a, c = np.radians(degrees), np.asarray(centre)

    def turned(points: np.ndarray) -> np.ndarray:
        d = points - c
        return c + np.stack([d[..., 0] * np.cos(a) - d[..., 1] * np.sin(a),
                             d[..., 0] * np.sin(a) + d[..., 1] * np.cos(a), d[..., 2]], -1)
    return turned


def translation(x: float, y: float, z: float, degrees_y: float = 0.0) -> np.ndarray:
    a = np.radians(degrees_y)
    m = np.eye(4)
    m[0, 0], m[0, 2], m[2, 0], m[2, 2] = np.cos(a), -np.sin(a), np.sin(a), np.cos(a)
    m[3, :3] = (x, y, z)
    return m


def read(path) -> tuple[np.ndarray, oiio.ImageSpec]:
    inp = oiio.ImageInput.open(str(path))
    spec = inp.spec()
    pixels = inp.read_image(oiio.FLOAT)
    inp.close()
    return pixels, spec


def channels(pixels: np.ndarray, spec: oiio.ImageSpec, *names: str) -> np.ndarray:
    return pixels[..., [list(spec.channelnames).index(n) for n in names]]


def rendered(render_to, tmp_path, body: str, ssaa: int, time: float, header: str = "",
             aovs: str = "[motion, position]", product: str | None = None):
    """The motion and position images (from ``product`` where a RenderProduct writes them),
    where a surface is, the manifest and the output folder."""
    stage = write(tmp_path, body, header)
    pipeline = tmp_path / "motion.yaml"
    pipeline.write_text(PIPELINE.format(ssaa=ssaa, aovs=aovs))
    out, manifest = render_to(stage, pipeline=str(pipeline), resolution=f"{SIZE}x{SIZE}", time=time)
    motion_file, position_file = (product, product) if product else ("motion.exr", "position.exr")
    pixels, spec = read(out / motion_file)
    motion = channels(pixels, spec, "motion.x", "motion.y")
    # Nuke's layer.channel names, 32-bit floats, and the convention in the header
    assert spec.channelformat(list(spec.channelnames).index("motion.x")) == oiio.FLOAT
    assert "pixels per frame" in spec.getattribute("usdrender:motion") and \
        "+y up" in spec.getattribute("usdrender:motion")
    if not product:
        assert spec.channelnames == ("motion.x", "motion.y")
    pixels, spec = read(out / position_file)
    P = channels(pixels, spec, "P.x", "P.y", "P.z")
    covered = np.abs(P).sum(-1) > 0
    return motion, P, covered, manifest, out


@pytest.mark.gl
def test_motion_of_moving_objects_matches_their_analytic_motion(render_to, tmp_path):
    body = camera(" = (0, 0, 20)", "double shutter:close = 0.5") + MOVING
    # ssaa 2: the motion is in the written image's pixels, not the render's
    motion, P, covered, manifest, out = rendered(render_to, tmp_path, body, ssaa=2, time=1.0)
    cam = translation(0, 0, 20)
    # each object's pixels (by its position at the frame), its move over the shutter (half a
    # frame) and its motion:blurScale; the motion per frame is the projected move over 0.5
    regions = {
        "Ball": (np.linalg.norm(P, axis=-1) < 1.3, (1.0, 0.4, -1.0), 1.0),
        "Sheet": ((P[..., 0] > 2.3) & (P[..., 1] > 2.3), (0.3, 0.0, 0.0), 1.0),
        "Field[0]": ((P[..., 1] < -2.5) & (P[..., 0] < 0), (0.5, 0.0, 0.0), 0.5),
        "Field[1]": ((P[..., 1] < -2.5) & (P[..., 0] > 0) & (P[..., 0] < 2.5), (0.0, 0.25, 0.0), 0.5),
        # 45 degrees about its centre over the shutter
        "Field[2]": ((P[..., 1] < -2.5) & (P[..., 0] > 2.5), turn_z((3.6, -3.4, 0.0), 45.0), 0.5),
    }
    for name, (pixels, move, scale) in regions.items():
        pixels &= covered
        assert pixels.sum() > 10, name
        after = move(P[pixels]) if callable(move) else P[pixels] + np.asarray(move)
        moved = project(after, cam) - project(P[pixels], cam)
        expected = moved / 0.5 * scale
        error = np.abs(motion[pixels] - expected).max()
        assert error < 0.05, (name, error)
        assert np.abs(expected).max() > 1.0, name  # the motion is pixels, not a rounding error
    # static and empty pixels: exactly 0; the mesh whose topology changes is 0 and named
    still = covered & (P[..., 0] < -2.5) & (P[..., 1] > 2.5)
    growing = covered & (P[..., 0] < -2.5) & (np.abs(P[..., 1] + 0.3) < 0.8)
    for pixels in (still, growing, ~covered):
        assert pixels.sum() > 10 and (motion[pixels] == 0.0).all()
    assert any("/Growing: its topology changes" in w for w in manifest["warnings"])
    stats = json.loads((out / "render.json").read_text())["stats"]["motion"]
    assert stats == {"shutter": [0.0, 0.5], "moving_meshes": 3}


# meshes and points moved by their own velocities (units per second: 24 is a unit a frame), as
# a simulation cache writes them: Sim has one sample, Splash's topology changes at every sample
# (interpolation cannot move it), Spray is a UsdGeomPoints
BY_VELOCITY = f'''
{quad("Sim", -3.5, 1.0, 2.0, ".timeSamples = { 1: [(-3.5, 1, 0), (-1.5, 1, 0), (-1.5, 3, 0), (-3.5, 3, 0)] }",
      "vector3f[] velocities.timeSamples = { 1: [(24, 0, 0), (24, 0, 0), (24, 0, 0), (24, 0, 0)] }")}
def Mesh "Splash" {{
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts.timeSamples = {{ 1: [4], 2: [3] }}
    int[] faceVertexIndices.timeSamples = {{ 1: [0, 1, 2, 3], 2: [0, 1, 2] }}
    point3f[] points.timeSamples = {{ 1: [(1, 1, 0), (3, 1, 0), (3, 3, 0), (1, 3, 0)],
        2: [(1, 1, 0), (3, 1, 0), (3, 3, 0)] }}
    vector3f[] velocities.timeSamples = {{ 1: [(0, -12, 0), (0, -12, 0), (0, -12, 0), (0, -12, 0)],
        2: [(0, 0, 0), (0, 0, 0), (0, 0, 0)] }}
}}
def Points "Spray" {{
    point3f[] points.timeSamples = {{ 1: [(0, -2.5, 0)] }}
    vector3f[] velocities.timeSamples = {{ 1: [(-48, 0, 0)] }}
    float[] widths = [1.6]
}}
'''


@pytest.mark.gl
def test_meshes_and_points_move_by_their_velocities(render_to, tmp_path):
    """USD's rule (UsdGeomPointBased::ComputePointsAtTime): points with velocities move from
    the sample at or before the frame, so a cache whose topology changes still has motion."""
    body = camera(" = (0, 0, 20)", "double shutter:close = 0.5") + BY_VELOCITY
    motion, P, covered, manifest, _ = rendered(render_to, tmp_path, body, ssaa=1, time=1.0)
    cam = translation(0, 0, 20)
    regions = {"Sim": ((P[..., 0] < -1.4) & (P[..., 1] > 0.9), (0.5, 0.0, 0.0)),
               "Splash": ((P[..., 0] > 0.9) & (P[..., 1] > 0.9), (0.0, -0.25, 0.0)),
               "Spray": (P[..., 1] < -1.5, (-1.0, 0.0, 0.0))}  # over the shutter, half a frame
    for name, (pixels, move) in regions.items():
        pixels &= covered
        assert pixels.sum() > 10, name
        expected = (project(P[pixels] + np.asarray(move), cam) - project(P[pixels], cam)) / 0.5
        assert np.abs(motion[pixels] - expected).max() < 0.05, name
        assert np.abs(expected).max() > 1.0, name
    assert not any("topology changes" in w for w in manifest["warnings"])


@pytest.mark.gl
def test_moving_camera_over_a_static_scene_is_its_reprojection(render_to, tmp_path):
    # the RenderSettings' shutter (-0.25 .. 0.25) over the camera's: both ends away from the frame;
    # its product (motion and P in one file) asks for the AOVs
    body = camera(".timeSamples = { 1: (0, 0, 20), 2: (2, 0, 19) }", "double shutter:close = 0.5",
                  "float xformOp:rotateY.timeSamples = { 1: 0, 2: 6 }") + '''
def RenderSettings "Settings" {
    rel camera = </Cam>
    rel products = </Frame>
    double shutter:open = -0.25
    double shutter:close = 0.25
}
def RenderProduct "Frame" {
    token productName = "frame.exr"
    rel orderedVars = [</Frame/MV>, </Frame/P>]
    def RenderVar "MV" {
        string sourceName = "motionvector"
        token dataType = "float2"
    }
    def RenderVar "P" {
        string sourceName = "P"
        token dataType = "point3f"
    }
}
def Cube "Near" {
    double size = 2
    double3 xformOp:translate = (-1.5, 0, 4)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Sphere "Far" {
    double radius = 3
    double3 xformOp:translate = (2.5, 0.5, -6)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
''' + quad("Wall", -30, -30, 60, extra="double3 xformOp:translate = (0, 0, -20)\n    "
            'uniform token[] xformOpOrder = ["xformOp:translate"]')
    header = '    renderSettingsPrimPath = "/Settings"\n'
    # the pipeline asks for no AOV: the RenderProduct's vars ask for motion and P
    motion, P, covered, manifest, _ = rendered(render_to, tmp_path, body, ssaa=1, time=1.5,
                                               header=header, aovs="[]", product="frame.exr")
    assert covered.all()
    opened, closed = translation(0.5, 0, 19.75, 1.5), translation(1.5, 0, 19.25, 4.5)
    # P's reprojection from the shutter's open to its close, over its half a frame
    expected = (project(P, closed) - project(P, opened)) / 0.5
    assert np.abs(motion - expected).max() < 0.05
    assert np.abs(expected[..., 0]).min() > 1.0


def test_motion_is_culled_and_not_extracted_unless_asked_for(tmp_path):
    from usdrender.frame_renderer import FrameRenderer
    from usdrender.render import RenderRequest

    stage = write(tmp_path, camera(" = (0, 0, 20)") + MOVING)
    asked = {}
    for aovs in ("[depth]", "[depth, motion]"):
        req = RenderRequest(stage=str(stage), outdir=str(tmp_path / "out"), time=1.0,
                            overrides=[f"aovs={aovs}"])
        renderer = FrameRenderer(req)
        try:
            wiring = renderer.pipeline.wire(requested=[*renderer.pipeline.spec.aovs, "beauty", "display"])
            culled = {node.name for node in wiring.nodes if node.culled}
            asked[aovs] = (renderer.needs_motion, "motion" in culled)
            # the scene as the render reads it: at other times only for the motion AOV
            scene = renderer.extract(renderer.timecode(1.0))
            assert (scene.motion is None) == (not renderer.needs_motion)
        finally:
            renderer.close()
    assert asked == {"[depth]": (False, True), "[depth, motion]": (True, False)}


def test_skinned_points_at_the_shutter_close_are_the_pose_there(tmp_path):
    """UsdSkel meshes move by their animation: the points at the close (one frame on: the
    camera-less stage's shutter) are the arm posed at time 2, worked by hand."""
    from helpers.skel_stages import arm_by_hand, arm_stage

    from usdrender.frame_renderer import FrameRenderer
    from usdrender.render import RenderRequest

    stage = arm_stage(tmp_path)
    renderer = FrameRenderer(RenderRequest(stage=str(stage), outdir=str(tmp_path / "out"), time=1.0,
                                           overrides=["aovs=[motion]"]))
    try:
        scene = renderer.extract(renderer.timecode(1.0))
    finally:
        renderer.close()
    ((_, close),) = scene.motion.positions
    ((_, moved),) = scene.motion.instances
    world = scene.meshes[0].instances[0] if moved is None else moved[0]
    posed = np.c_[close, np.ones(len(close))] @ world
    assert scene.motion.shutter == (0.0, 1.0)
    assert np.abs(posed[:, :3] - arm_by_hand(2, "classicLinear")).max() < 1e-5
