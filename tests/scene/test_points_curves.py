"""UsdGeomPoints (spheres) and UsdGeomBasisCurves (ribbons and tubes) against analytic coverage
through an orthographic camera, cubic bases and wraps against their definitions, per-point
colours, and PointInstancer prototypes defined under an ``over``."""

import numpy as np
import pytest
from helpers.stages import write_stage
from pxr import Usd

from usdrender.output.images import channels_by_name
from usdrender.scene import extract_scene, open_stage, resolve_time
from usdrender.scene.curves import BASES, curve_topology, extract_curves
from usdrender.scene.types import PrimvarSource

pytestmark = pytest.mark.gl

# 4 x 4 scene units seen straight down -Z over 80 x 80 pixels: 20 pixels per unit
PIXELS_PER_UNIT = 20
ORTHO = '''
def Camera "Cam" {
    token projection = "orthographic"
    float horizontalAperture = 40
    float verticalAperture = 40
    float2 clippingRange = (0.1, 100)
    double3 xformOp:translate = (0, 0, 10)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def DistantLight "Sun" {
    float inputs:intensity = 3.14159
}
'''


def _coverage(render_to, stage_dir, body):
    out, _ = render_to(write_stage(stage_dir, ORTHO + body), resolution="80x80",
                       pipeline="deferred_basic")
    return channels_by_name(out / "beauty.exr", ("A",))[..., 0] > 0.5, out


def _runs(mask: np.ndarray, axis: int) -> np.ndarray:
    """Covered pixels along each row (axis 1) or column (axis 0)."""
    return mask.sum(axis=axis)


@pytest.mark.parametrize("width", [1.0, 2.2])
def test_point_is_a_disc_of_its_width(render_to, stage_dir, width):
    covered, out = _coverage(render_to, stage_dir, f'''
def Points "Dots" {{
    point3f[] points = [(0, 0, 0)]
    float[] widths = [{width}]
}}
''')
    want = width * PIXELS_PER_UNIT
    # the widest row and column are the disc's diameter, within a pixel
    assert abs(_runs(covered, 1).max() - want) <= 1.0
    assert abs(_runs(covered, 0).max() - want) <= 1.0
    # and the area is the disc's (a square of that width would cover 27 % more)
    assert covered.sum() == pytest.approx(np.pi / 4 * want ** 2, rel=0.05)
    # sphere normals: the centre faces the camera, the rim sideways
    normal = channels_by_name(out / "normal.exr", ("N.x", "N.y", "N.z"))
    assert normal[40, 40, 2] > 0.99 and normal[40, 40 + int(want / 2) - 1, 0] > 0.7
    depth = channels_by_name(out / "depth.exr", ("Z",))[..., 0]
    assert depth[40, 40] == pytest.approx(10 - width / 2, abs=0.02)


def test_points_default_width_and_per_point_colour(render_to, stage_dir):
    _, out = _coverage(render_to, stage_dir, '''
def Points "Dots" {
    point3f[] points = [(-1, 0, 0), (1, 0, 0)]
    color3f[] primvars:displayColor = [(1, 0, 0), (0, 0, 1)] (interpolation = "vertex")
}
''')
    albedo = channels_by_name(out / "albedo.exr", ("R", "G", "B"))
    np.testing.assert_allclose(albedo[40, 20], [1, 0, 0], atol=1e-3)
    np.testing.assert_allclose(albedo[40, 60], [0, 0, 1], atol=1e-3)
    covered = channels_by_name(out / "beauty.exr", ("A",))[..., 0] > 0.5
    assert abs(covered[:, :40].sum(1).max() - PIXELS_PER_UNIT) <= 1  # width 1 by default


def test_straight_ribbon_has_its_width(render_to, stage_dir):
    """A linear curve with normals toward the camera: a strip of exactly its width."""
    covered, out = _coverage(render_to, stage_dir, '''
def BasisCurves "Strip" {
    uniform token type = "linear"
    int[] curveVertexCounts = [2]
    point3f[] points = [(-1.5, 0, 0), (1.5, 0, 0)]
    float[] widths = [0.6] (interpolation = "constant")
    normal3f[] normals = [(0, 0, 1), (0, 0, 1)] (interpolation = "vertex")
    color3f[] primvars:displayColor = [(0.2, 0.8, 0.3)]
}
''')
    columns = _runs(covered, 0)
    assert np.all(np.abs(columns[10:70] - 0.6 * PIXELS_PER_UNIT) <= 1)
    assert abs(_runs(covered, 1).max() - 3.0 * PIXELS_PER_UNIT) <= 1
    normal = channels_by_name(out / "normal.exr", ("N.x", "N.y", "N.z"))
    np.testing.assert_allclose(normal[40, 40], [0, 0, 1], atol=1e-3)
    albedo = channels_by_name(out / "albedo.exr", ("R", "G", "B"))
    np.testing.assert_allclose(albedo[40, 40], [0.2, 0.8, 0.3], atol=1e-3)


def test_tube_without_normals_has_its_width_and_round_normals(render_to, stage_dir):
    covered, out = _coverage(render_to, stage_dir, '''
def BasisCurves "Tube" {
    uniform token type = "linear"
    int[] curveVertexCounts = [2]
    point3f[] points = [(0, -1.5, 0), (0, 1.5, 0)]
    float[] widths = [1, 1] (interpolation = "vertex")
}
''')
    rows = _runs(covered, 1)
    # an 8-sided tube's silhouette is between its inscribed and circumscribed widths
    assert np.all((rows[10:70] >= np.cos(np.pi / 8) * 20 - 1) & (rows[10:70] <= 20 + 1))
    normal = channels_by_name(out / "normal.exr", ("N.x", "N.y", "N.z"))
    assert normal[40, 40, 2] > 0.9 and normal[40, 31, 0] < -0.5 and normal[40, 49, 0] > 0.5


_STAGES = []  # in-memory stages outlive the prims the tests hold


def _curve_stage(kind, basis, wrap, points, extra=""):
    stage = Usd.Stage.CreateInMemory()
    _STAGES.append(stage)
    stage.GetRootLayer().ImportFromString(f'''#usda 1.0
def BasisCurves "C" {{
    uniform token type = "{kind}"
    uniform token basis = "{basis}"
    uniform token wrap = "{wrap}"
    int[] curveVertexCounts = [{len(points)}]
    point3f[] points = {[tuple(p) for p in np.asarray(points).tolist()]}
    float[] widths = [0.1] (interpolation = "constant")
    {extra}
}}''')
    return stage.GetPrimAtPath("/C")


def _centres(arrays):
    return arrays.positions.reshape(-1, 8, 3).mean(axis=1)  # tube rings


@pytest.mark.parametrize("basis", ["bezier", "bspline", "catmullRom"])
def test_cubic_samples_follow_the_basis_matrix(basis):
    rng = np.random.default_rng(3)
    points = rng.normal(size=(7, 3)).round(3)
    arrays = extract_curves(_curve_stage("cubic", basis, "nonperiodic", points), Usd.TimeCode.Default(),
                            PrimvarSource())
    topo = curve_topology(np.array([7]), "cubic", basis, "nonperiodic")
    first = points[topo.controls[0]]
    t = 0.5
    want = np.array([t ** 3, t ** 2, t, 1]) @ BASES[basis] @ first
    np.testing.assert_allclose(_centres(arrays)[4], want, atol=1e-5)  # sample 4 of 8: t = 0.5


def test_segment_counts_and_wraps():
    seg = {(k, b, w): curve_topology(np.array([n]), k, b, w).controls.shape[0]
           for k, b, w, n in [("cubic", "bezier", "nonperiodic", 7), ("cubic", "bezier", "periodic", 6),
                              ("cubic", "bspline", "nonperiodic", 6), ("cubic", "bspline", "periodic", 6),
                              ("cubic", "catmullRom", "pinned", 6), ("linear", "bezier", "periodic", 5),
                              ("linear", "bezier", "nonperiodic", 5)]}
    assert seg == {("cubic", "bezier", "nonperiodic"): 2, ("cubic", "bezier", "periodic"): 2,
                   ("cubic", "bspline", "nonperiodic"): 3, ("cubic", "bspline", "periodic"): 6,
                   ("cubic", "catmullRom", "pinned"): 5, ("linear", "bezier", "periodic"): 5,
                   ("linear", "bezier", "nonperiodic"): 4}
    assert isinstance(curve_topology(np.array([6]), "cubic", "bezier", "nonperiodic"), str)


@pytest.mark.parametrize("basis", ["bspline", "catmullRom"])
def test_pinned_curves_reach_their_end_points(basis):
    points = np.array([(0, 0, 0), (1, 2, 0), (2, -1, 0), (3, 1, 0), (4, 0, 0)], float)
    pinned = _centres(extract_curves(_curve_stage("cubic", basis, "pinned", points),
                                     Usd.TimeCode.Default(), PrimvarSource()))
    np.testing.assert_allclose(pinned[0], points[0], atol=1e-6)
    np.testing.assert_allclose(pinned[-1], points[-1], atol=1e-6)
    loose = _centres(extract_curves(_curve_stage("cubic", basis, "nonperiodic", points),
                                    Usd.TimeCode.Default(), PrimvarSource()))
    assert np.linalg.norm(loose[0] - points[0]) > 0.1


def test_periodic_curve_closes_and_varying_widths_interpolate():
    square = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], float)
    prim = _curve_stage("linear", "bezier", "periodic", square,
                        'float[] primvars:w = [1, 2, 3, 4] (interpolation = "varying")')
    arrays = extract_curves(prim, Usd.TimeCode.Default(), PrimvarSource(a="w"))
    # 4 samples, closed: 4 segments of 8 quads
    assert arrays.indices.shape[0] == 4 * 8 * 2
    np.testing.assert_allclose(arrays.colors[::8, 3], [1, 2, 3, 4])


def test_bad_curves_warn_and_skip(stage_dir):
    from usdrender import log

    log.take_warnings()
    prim = _curve_stage("cubic", "bezier", "nonperiodic", np.zeros((5, 3)))
    assert extract_curves(prim, Usd.TimeCode.Default(), PrimvarSource()) is None
    assert any("4 + 3n" in w for w in log.take_warnings())


def _line_with_widths(widths: str):
    stage = Usd.Stage.CreateInMemory()
    _STAGES.append(stage)
    stage.GetRootLayer().ImportFromString(f'''#usda 1.0
def BasisCurves "C" {{
    uniform token type = "linear"
    int[] curveVertexCounts = [3]
    point3f[] points = [(0, 0, 0), (0, 1, 0), (0, 2, 0)]
    float[] widths = {widths} (interpolation = "vertex")
}}''')
    return extract_curves(stage.GetPrimAtPath("/C"), Usd.TimeCode.Default(), PrimvarSource())


def test_non_finite_and_negative_widths_warn_and_take_the_default_width():
    """A NaN width would make every bound of the tube NaN (and the tube vanish as 'too far'):
    each bad width is the default width instead, with one warning naming the attribute."""
    from usdrender import log
    from usdrender.scene.curves import DEFAULT_WIDTH

    log.take_warnings()
    bad = _line_with_widths("[0.2, nan, -1]")
    warnings = log.take_warnings()
    good = _line_with_widths(f"[0.2, {DEFAULT_WIDTH}, {DEFAULT_WIDTH}]")
    assert np.isfinite(bad.positions).all()
    np.testing.assert_array_equal(bad.positions, good.positions)
    assert [w for w in warnings if "widths" in w] == [
        "/C: 2 of 3 widths are negative or not finite (first: nan); those use 1.0"]


def test_point_instancer_prototypes_under_an_over_draw(stage_dir):
    body = '''
def PointInstancer "Scatter" {
    rel prototypes = </Scatter/Protos/Ball>
    int[] protoIndices = [0, 0, 0]
    point3f[] positions = [(0, 0, 0), (2, 0, 0), (4, 0, 0)]
    over "Protos" {
        def Sphere "Ball" {
            double radius = 0.5
        }
    }
}
'''
    stage = open_stage(str(write_stage(stage_dir, body)))
    scene = extract_scene(stage, resolve_time(stage, None))
    assert [(m.path, m.instances.shape[0]) for m in scene.meshes] == [("/Scatter/Protos/Ball", 3)]
