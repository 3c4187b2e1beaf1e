"""Composition (references, payloads, variants, usdz), frame ranges and --strict."""

import json

import numpy as np
import pytest
from helpers.stages import write_stage
from pxr import Usd

from usdrender.errors import InputError
from usdrender.frames import frame_suffix, parse_frames
from usdrender.output.images import channels_by_name

pytestmark = pytest.mark.gl

ASSET = '''
def Xform "Asset" (
    variants = { string shape = "box" }
    prepend variantSets = "shape"
) {
    variantSet "shape" = {
        "box" {
            def Cube "Geo" {
                double size = 2
            }
        }
        "ball" {
            def Sphere "Geo" {
                double radius = 1
            }
        }
    }
}
'''
CAMERA = '''
def Camera "Cam" {
    double3 xformOp:translate = (0, 0, 12)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
'''


@pytest.mark.parametrize("spec, frames", [
    ("1:4", [1, 2, 3, 4]), ("1:10x3", [1, 4, 7, 10]), ("1,5,9", [1, 5, 9]),
    ("1:3,10", [1, 2, 3, 10]), ("2.5", [2.5]), ("0:1x0.5", [0, 0.5, 1]),
])
def test_frame_specs(spec, frames):
    assert parse_frames(spec) == frames


@pytest.mark.parametrize("spec", ["a:b", "5:1", "1:5x0", "1::2", ""])
def test_bad_frame_specs(spec):
    with pytest.raises(InputError, match="--frames"):
        parse_frames(spec)


def test_frame_suffix():
    assert frame_suffix(7, 4) == "0007" and frame_suffix(12.25, 3) == "012.250"


def test_frames_write_numbered_files_and_reuse_the_upload(render_to, stage_dir):
    body = CAMERA + '''
def Cube "Mover" {
    double size = 1
    double3 xformOp:translate.timeSamples = { 1: (-3, 0, 0), 3: (3, 0, 0) }
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Cube "Still" {
    double size = 1
    double3 xformOp:translate = (0, 2.5, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
'''
    out, manifest = render_to(write_stage(stage_dir, body), resolution="64x64", frames="1:3",
                              frame_padding=3)
    names = sorted(p.name for p in out.iterdir())
    assert "beauty.001.exr" in names and "beauty.003.png" in names and "depth.002.exr" in names
    assert "beauty.exr" not in names
    frames = json.loads((out / "render.json").read_text())["frames"]
    assert [f["time"] for f in frames] == [1.0, 2.0, 3.0]
    # only the per-object transforms change between frames: geometry is uploaded once
    assert frames[1]["uploaded"] == ["objects"] and frames[2]["uploaded"] == ["objects"]

    def centroid_x(name):
        alpha = channels_by_name(out / name, ("A",))[..., 0]
        alpha[:20] = 0  # leave out the still cube at the top
        return np.argwhere(alpha > 0)[:, 1].mean()

    xs = [centroid_x(f"beauty.00{i}.exr") for i in (1, 2, 3)]
    assert xs[0] < 24 < xs[1] < 40 < xs[2]


def test_variants_and_references(render_to, stage_dir):
    write_stage(stage_dir, ASSET, "asset.usda")
    body = CAMERA + 'def Xform "Ref" (prepend references = @./asset.usda@</Asset>) {\n}\n'
    stage = write_stage(stage_dir, body)
    _, box = render_to(stage, resolution="32x32")
    _, ball = render_to(stage, resolution="32x32", variants=["/Ref:shape=ball"])
    assert box["scene"]["triangles"] == 12 and ball["scene"]["triangles"] > 1000
    with pytest.raises(InputError, match="no variant 'cone'"):
        render_to(stage, resolution="32x32", variants=["/Ref:shape=cone"])
    with pytest.raises(InputError, match="has no variant set 'size'"):
        render_to(stage, resolution="32x32", variants=["/Ref:size=big"])
    with pytest.raises(InputError, match="expected /Prim/Path:variantSet=variant"):
        render_to(stage, resolution="32x32", variants=["Ref=ball"])


def test_payloads_load_by_default(render_to, stage_dir):
    write_stage(stage_dir, 'def Xform "Asset" {\n def Cube "Geo" {\n }\n}\n', "payload.usda")
    body = CAMERA + '''def Xform "P" (prepend payload = @./payload.usda@</Asset>) {
}
def Sphere "Always" {
    double3 xformOp:translate = (3, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
'''
    stage = write_stage(stage_dir, body)
    _, loaded = render_to(stage, resolution="32x32")
    _, unloaded = render_to(stage, resolution="32x32", load_payloads=False)
    assert loaded["scene"]["meshes"] == 2 and unloaded["scene"]["meshes"] == 1


@pytest.mark.parametrize("arc, layer", [("references", "missing.usda"),
                                        ("payload", "missing_payload.usda")])
def test_broken_reference_or_payload_warns_and_strict_fails(render_to, stage_dir, arc, layer):
    body = CAMERA + f'def Xform "Gone" (prepend {arc} = @./{layer}@) {{\n}}\ndef Cube "C" {{\n}}\n'
    stage = write_stage(stage_dir, body)
    out, manifest = render_to(stage, resolution="32x32")
    assert any(layer in w for w in manifest["warnings"])
    with pytest.raises(InputError, match=f"--strict: composition: .*{layer}"):
        render_to(stage, resolution="32x32", strict=True)


def test_usdz_package_renders(render_to, stage_dir):
    from pxr import UsdUtils

    src = write_stage(stage_dir, CAMERA + 'def Cube "C" {\n double size = 3\n}\n', "pkg.usda")
    usdz = stage_dir / "pkg.usdz"
    assert UsdUtils.CreateNewUsdzPackage(str(src), str(usdz))
    out, manifest = render_to(usdz, resolution="32x32")
    assert manifest["scene"]["triangles"] == 12
    assert (channels_by_name(out / "beauty.exr", ("A",)) > 0).mean() > 0.2


def test_warnings_of_a_frame_range_are_given_once_and_kept(render_to, stage_dir, capsys):
    body = '''
def Cube "C" {
    double3 xformOp:translate.timeSamples = { 1: (0, 0, 0), 3: (1, 0, 0) }
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
'''
    out, manifest = render_to(write_stage(stage_dir, body), resolution="16x16", frames="1:3")
    assert manifest["warnings"].count(
        "stage has no lights; using a camera headlight (--headlight forces it)") == 1
    assert capsys.readouterr().err.count("stage has no lights") == 1


def test_time_sampled_points_normals_camera_and_light(render_to, stage_dir):
    """Points, normals, camera and light attributes are read at each frame's time; a frame
    whose points change uploads the vertex data again, and only what changed."""
    from usdrender.scene import extract_scene, open_stage

    body = '''
def Camera "Cam" {
    float focalLength.timeSamples = { 1: 35, 3: 70 }
    double3 xformOp:translate = (0, 0, 12)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def SphereLight "Bulb" {
    float inputs:intensity.timeSamples = { 1: 10, 3: 30 }
    double3 xformOp:translate = (0, 0, 3)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Mesh "Quad" {
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points.timeSamples = {
        1: [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)],
        3: [(-3, -1, 0), (3, -1, 0), (3, 1, 0), (-3, 1, 0)],
    }
    normal3f[] normals.timeSamples = {
        1: [(0, 0, 1), (0, 0, 1), (0, 0, 1), (0, 0, 1)],
        3: [(0, 0.6, 0.8), (0, 0.6, 0.8), (0, 0.6, 0.8), (0, 0.6, 0.8)],
    }
    uniform token normals:interpolation = "vertex"
    uniform token subdivisionScheme = "none"
}
'''
    path = write_stage(stage_dir, body)
    stage = open_stage(str(path))
    scenes = {t: extract_scene(stage, Usd.TimeCode(t)) for t in (1, 2, 3)}
    for t, half_width, focal, intensity in ((1, 1, 35, 10), (2, 2, 52.5, 20), (3, 3, 70, 30)):
        (quad,) = scenes[t].meshes
        assert quad.positions[:, 0].max() == pytest.approx(half_width)
        assert scenes[t].camera.focal_length == pytest.approx(focal)
        assert scenes[t].lights.radiant[0] / scenes[1].lights.radiant[0] == pytest.approx(intensity / 10)
    n1, n3 = scenes[1].meshes[0].normals[0], scenes[3].meshes[0].normals[0]
    np.testing.assert_allclose(n1, [0, 0, 1], atol=1e-6)
    np.testing.assert_allclose(n3, [0, 0.6, 0.8], atol=1e-6)
    _, manifest = render_to(path, resolution="32x32", frames="1:3")
    frames = manifest["frames"]
    # new points and normals (vertex buffer) and intensities (lights); topology stays
    assert [sorted(f["uploaded"]) for f in frames[1:]] == [["lights", "vbo"], ["lights", "vbo"]]


def test_subdivision_meshes_render_their_cage_with_one_warning(render_to, stage_dir):
    quads = "".join(f'''
def Mesh "Cage{i}" {{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [({i}, 0, 0), ({i + 1}, 0, 0), ({i + 1}, 1, 0), ({i}, 1, 0)]
}}''' for i in range(3))  # subdivisionScheme unauthored: catmullClark
    out, manifest = render_to(write_stage(stage_dir, CAMERA + quads), resolution="32x32")
    cage = [w for w in manifest["warnings"] if "subdivision mesh(es) render their control cage" in w]
    assert len(cage) == 1 and cage[0].startswith("3 subdivision mesh(es)")
    assert channels_by_name(out / "beauty.exr", ("A",)).max() > 0  # the cages are drawn
