"""Stages written to break a render, as a user or a downloaded file would give them: degenerate
transforms (a prim or an instance scaled to zero is not drawn: the image equals the render
without it), files that would hang or exhaust memory, .usdz packages, deep nesting and quiet
bad values. Each asserts the exit code, the one warning or error line and, where it renders,
the pixels."""

from __future__ import annotations

import numpy as np
import pytest
from helpers.stages import write_stage
from typer.testing import CliRunner

from usdrender.cli import app
from usdrender.output.images import channels_by_name

pytestmark = pytest.mark.gl

CAMERA_LIGHT = '''
def Camera "Cam" {
    double3 xformOp:translate = (0, 0, 6)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def DistantLight "Sun" {
    float3 xformOp:rotateXYZ = (-30, 20, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}
def Sphere "Other" {
    double radius = 0.8
    double3 xformOp:translate = (-1.2, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
'''

TRIANGLE = '''
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0, -1, 0), (2, -1, 0), (1, 1, 0)]
'''


def run(*args) -> object:
    return CliRunner().invoke(app, [str(a) for a in args])


def render(stage, out, *flags) -> object:
    return run("render", stage, "-o", out, "--res", "16x16", *flags)


def beauty(folder, name: str = "beauty.exr") -> np.ndarray:
    return channels_by_name(folder / name, ("R", "G", "B", "A"))


def lines_with(output: str, text: str) -> list[str]:
    return [line for line in output.splitlines() if text in line]


def _hidden(kind: str, scale: str, extra: str = "") -> str:
    body = TRIANGLE if kind == "Mesh" else ""
    return f'''
def {kind} "Hidden" {{{body}{extra}
    float3 xformOp:scale = {scale}
    double3 xformOp:translate = (1, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"]
}}
'''


@pytest.mark.parametrize("kind", ["Cube", "Sphere", "Mesh"])
def test_a_prim_scaled_to_zero_is_not_drawn(tmp_path, kind):
    hidden = write_stage(tmp_path, CAMERA_LIGHT + _hidden(kind, "(1, 0, 1)"), "hidden.usda")
    without = write_stage(tmp_path, CAMERA_LIGHT, "without.usda")
    shown = write_stage(tmp_path, CAMERA_LIGHT + _hidden(kind, "(1, 1, 1)"), "shown.usda")
    result = render(hidden, tmp_path / "a")
    assert result.exit_code == 0, result.output
    assert len(lines_with(result.output, "/Hidden: its transform is singular (scaled to 0 on some "
                                         "axis); not drawn")) == 1, result.output
    assert render(without, tmp_path / "b").exit_code == 0
    assert render(shown, tmp_path / "c").exit_code == 0
    a, b, c = beauty(tmp_path / "a"), beauty(tmp_path / "b"), beauty(tmp_path / "c")
    np.testing.assert_array_equal(a, b)
    assert np.abs(c - b).max() > 0.05  # the prim, unscaled, is in view

    strict = render(hidden, tmp_path / "d", "--strict")
    assert strict.exit_code == 2, strict.output
    assert "/Hidden: its transform is singular" in strict.output
    assert "Traceback" not in strict.output and not (tmp_path / "d" / "beauty.exr").exists()


def test_a_point_instancer_entry_scaled_to_zero_is_not_drawn(tmp_path):
    def instancer(positions: str, scales: str, ids: str) -> str:
        return f'''
def PointInstancer "PI" {{
    point3f[] positions = {positions}
    float3[] scales = {scales}
    int[] protoIndices = {ids}
    rel prototypes = </PI/Protos/Ball>
    def Scope "Protos" {{
        def Sphere "Ball" {{
            double radius = 0.6
        }}
    }}
}}
'''
    hidden = write_stage(tmp_path, CAMERA_LIGHT + instancer("[(1, 1, 0), (1, -1, 0)]",
                                                            "[(0, 0, 0), (1, 1, 1)]", "[0, 0]"),
                         "hidden.usda")
    one = write_stage(tmp_path, CAMERA_LIGHT + instancer("[(1, -1, 0)]", "[(1, 1, 1)]", "[0]"),
                      "one.usda")
    result = render(hidden, tmp_path / "a")
    assert result.exit_code == 0, result.output
    assert len(lines_with(result.output, "/PI: instances whose scales or orientations make their "
                                         "transform singular")) == 1, result.output
    assert render(one, tmp_path / "b").exit_code == 0
    np.testing.assert_array_equal(beauty(tmp_path / "a"), beauty(tmp_path / "b"))
    assert render(hidden, tmp_path / "c", "--strict").exit_code == 2


def test_prototypes_under_a_scope_scaled_to_zero_are_drawn(tmp_path):
    """A PointInstancer's prototypes keep only their own transform: a Scope of prototypes
    scaled to zero (to hide the originals) does not reach the instances."""
    def stage(scale: str, name: str):
        return write_stage(tmp_path, CAMERA_LIGHT + f'''
def PointInstancer "PI" {{
    point3f[] positions = [(1, 0, 0)]
    int[] protoIndices = [0]
    rel prototypes = </PI/Protos/Ball>
    def Xform "Protos" {{
        float3 xformOp:scale = {scale}
        uniform token[] xformOpOrder = ["xformOp:scale"]
        def Sphere "Ball" {{
            double radius = 0.6
        }}
    }}
}}
''', name)
    result = render(stage("(0, 0, 0)", "zero.usda"), tmp_path / "a")
    assert result.exit_code == 0, result.output
    assert "singular" not in result.output
    assert render(stage("(1, 1, 1)", "one.usda"), tmp_path / "b").exit_code == 0
    np.testing.assert_array_equal(beauty(tmp_path / "a"), beauty(tmp_path / "b"))


def test_a_frame_range_goes_on_through_a_scale_of_zero(tmp_path):
    animated = write_stage(tmp_path, CAMERA_LIGHT + _hidden("Mesh", "(1, 1, 1)").replace(
                               "float3 xformOp:scale = (1, 1, 1)",
                               "float3 xformOp:scale.timeSamples = {1: (1, 1, 1), 2: (0, 0, 0), "
                               "3: (1, 1, 1)}"), "animated.usda")
    result = render(animated, tmp_path / "a", "--frames", "1:3")
    assert result.exit_code == 0, result.output
    assert len(lines_with(result.output, "/Hidden: its transform is singular")) == 1, result.output
    assert render(write_stage(tmp_path, CAMERA_LIGHT, "without.usda"), tmp_path / "b").exit_code == 0
    assert render(write_stage(tmp_path, CAMERA_LIGHT + _hidden("Mesh", "(1, 1, 1)"), "shown.usda"),
                  tmp_path / "c").exit_code == 0
    frames = [beauty(tmp_path / "a", f"beauty.000{i}.exr") for i in (1, 2, 3)]
    np.testing.assert_array_equal(frames[1], beauty(tmp_path / "b"))
    np.testing.assert_array_equal(frames[0], beauty(tmp_path / "c"))
    np.testing.assert_array_equal(frames[2], beauty(tmp_path / "c"))


def test_a_stage_whose_every_prim_is_scaled_to_zero_renders_the_background(tmp_path):
    stage = write_stage(tmp_path, CAMERA_LIGHT.replace('"Other" {', '"Other" {\n    float3 '
                                                       'xformOp:scale = (0, 0, 0)').replace(
        '["xformOp:translate"]\n}\n', '["xformOp:translate", "xformOp:scale"]\n}\n'))
    result = render(stage, tmp_path / "a")
    assert result.exit_code == 0, result.output
    assert "/Other: its transform is singular" in result.output
    assert (beauty(tmp_path / "a")[..., 3] == 0).all()


@pytest.mark.parametrize("kind", ["SphereLight", "RectLight", "DistantLight"])
def test_a_light_scaled_to_zero_is_skipped(tmp_path, kind):
    light = f'''
def {kind} "Zero" {{
    float inputs:intensity = 5
    float3 xformOp:scale = (0, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:scale"]
}}
'''
    result = render(write_stage(tmp_path, CAMERA_LIGHT + light, "zero.usda"), tmp_path / "a")
    assert result.exit_code == 0, result.output
    assert len(lines_with(result.output, "/Zero: its transform is singular (scaled to 0 on some "
                                         "axis); light skipped")) == 1, result.output
    assert render(write_stage(tmp_path, CAMERA_LIGHT, "without.usda"), tmp_path / "b").exit_code == 0
    np.testing.assert_array_equal(beauty(tmp_path / "a"), beauty(tmp_path / "b"))


def test_normal_matrices_invert_nothing():
    from usdrender.gpu.scene_buffers import normal_matrices
    from usdrender.scene.validate import singular_rows

    rng = np.random.default_rng(7)
    m = np.tile(np.eye(4), (64, 1, 1))
    m[:, :3, :3] = rng.normal(size=(64, 3, 3))
    m[0, :3, :3] = np.diag([1.0, 0.0, 1.0])  # scaled to zero on y
    m[1, :3, :3] = np.diag([1e-30, 1e-30, 1e-30])  # tiny but not singular
    m[2, :3, :3] = np.diag([-1.0, 1.0, 1.0])  # a mirror
    singular = singular_rows(m)
    assert singular[0] and not singular[1:].any()
    normal = normal_matrices(m)[:, :3, :3]
    assert np.isfinite(normal).all() and np.abs(normal).max() <= 1.0
    reference = np.transpose(np.linalg.inv(m[1:, :3, :3]), (0, 2, 1))

    def unit(a):  # a normal matrix matters up to a positive factor (normals are normalized)
        return a / np.linalg.norm(a, axis=(1, 2))[:, None, None]

    np.testing.assert_allclose(unit(normal[1:]), unit(reference), atol=1e-9)  # never flipped
