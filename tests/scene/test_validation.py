"""Non-finite and degenerate input: a camera that cannot make an image is an error naming the
camera and attribute; a mesh with a broken transform, an implicit prim with a bad size, a light
with a bad radius and a non-finite material value are warned about (as bad input, so --strict
fails) and skipped or given their defaults; pipeline floats refuse NaN and Inf."""

import numpy as np
import pytest
from helpers.stages import floor_stage, write_stage

from usdrender import log
from usdrender.errors import InputError
from usdrender.pipeline import load_pipeline
from usdrender.scene import extract_scene, open_stage, resolve_time
from usdrender.scene.meshes import smooth_point_normals

pytestmark = pytest.mark.gl


def _scene(path, **kwargs):
    log.begin_render()
    stage = open_stage(str(path))
    return extract_scene(stage, resolve_time(stage, None), stage_path=str(path), **kwargs)


def _camera_stage(folder, **attrs):
    values = {"focalLength": "50", "horizontalAperture": "20", "verticalAperture": "15",
              "horizontalApertureOffset": "0", "clippingRange": "(1, 100)",
              "translate": "(0, 0, 10)", "projection": '"perspective"', "fStop": "1", **attrs}
    return write_stage(folder, f'''
def Camera "Cam" {{
    float focalLength = {values["focalLength"]}
    float horizontalAperture = {values["horizontalAperture"]}
    float verticalAperture = {values["verticalAperture"]}
    float horizontalApertureOffset = {values["horizontalApertureOffset"]}
    float2 clippingRange = {values["clippingRange"]}
    token projection = {values["projection"]}
    float exposure:fStop = {values["fStop"]}
    double3 xformOp:translate = {values["translate"]}
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
def Cube "Box" {{
}}
''')


@pytest.mark.parametrize("attrs, message", [
    ({"focalLength": "0"}, "/Cam.focalLength: must be a positive, finite number (got 0.0)"),
    ({"focalLength": "-50"}, "/Cam.focalLength: must be a positive, finite number (got -50.0)"),
    ({"focalLength": "nan"}, "/Cam.focalLength: must be a positive, finite number (got nan)"),
    ({"horizontalAperture": "0"}, "/Cam.horizontalAperture: must be a positive, finite number (got 0.0)"),
    ({"verticalAperture": "inf"}, "/Cam.verticalAperture: must be a positive, finite number (got inf)"),
    ({"horizontalApertureOffset": "nan"}, "/Cam.horizontalApertureOffset: is not finite (got nan)"),
    ({"clippingRange": "(0, 0)"}, "/Cam.clippingRange: near must be greater than 0 for a perspective "
                                  "camera (got (0.0, 0.0))"),
    ({"clippingRange": "(100, 1)"}, "/Cam.clippingRange: near must be less than far (got (100.0, 1.0))"),
    ({"clippingRange": "(5, 5)", "projection": '"orthographic"'},
     "/Cam.clippingRange: near must be less than far (got (5.0, 5.0))"),
    ({"clippingRange": "(1, inf)"}, "/Cam.clippingRange: must be finite (got (1.0, inf))"),
    ({"translate": "(nan, 0, 0)"}, "/Cam.xformOp:*: its world transform has NaN or infinite"),
    ({"translate": "(1e39, 0, 0)"}, "/Cam.xformOp:*: its world transform has NaN or infinite"),
    ({"fStop": "0"}, "/Cam.exposure: exposure, exposure:iso, :time, :fStop and :responsivity give"),
    ({"fStop": "nan"}, "/Cam.exposure: exposure, exposure:iso, :time, :fStop and :responsivity give"),
])
def test_a_camera_that_cannot_make_an_image_names_camera_and_attribute(tmp_path, attrs, message):
    with pytest.raises(InputError) as err:
        _scene(_camera_stage(tmp_path, **attrs))
    assert str(err.value).startswith(message)


def test_valid_cameras_pass(tmp_path):
    assert _scene(_camera_stage(tmp_path)).camera.path == "/Cam"
    ortho = _camera_stage(tmp_path, projection='"orthographic"', focalLength="0", clippingRange="(0, 10)")
    assert _scene(ortho).camera.projection == "orthographic"  # focal length unused, near may be 0


def test_geometry_beyond_the_gpus_range_is_skipped(tmp_path):
    """Points near the float limit are finite, but their differences and squares overflow on
    the GPU (bounds, shadow maps, distances): the mesh is skipped, naming it."""
    path = write_stage(tmp_path, '''
def Mesh "Huge" {
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(-3e38, 0, 0), (3e38, 0, 0), (0, 3e38, 0)]
}
''')
    with pytest.raises(InputError, match="stage has no renderable geometry"):
        _scene(path)
    assert any("/Huge: it reaches farther than 1e18 from the origin" in w
               for w in log.bad_input_warnings())


BAD_TRANSFORMS = '''
def Camera "Cam" {
    double3 xformOp:translate = (0, 0, 10)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Cube "Good" {
}
def Cube "Bad" {
    double3 xformOp:translate = (nan, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Cube "Scaled" {
    double3 xformOp:scale = (1e39, 1, 1)
    uniform token[] xformOpOrder = ["xformOp:scale"]
}
def PointInstancer "Points" {
    rel prototypes = </Points/Proto>
    int[] protoIndices = [0, 0, 0]
    point3f[] positions = [(0, 0, 0), (nan, 0, 0), (2, 0, 0)]
    def Cube "Proto" {
    }
}
def Sphere "Flat" {
    double radius = -1
}
def Cylinder "NaN" {
    double height = nan
}
'''


def test_meshes_with_non_finite_transforms_and_bad_sizes_are_skipped_with_warnings(tmp_path):
    scene = _scene(write_stage(tmp_path, BAD_TRANSFORMS))
    meshes = {m.path: m for m in scene.meshes}
    assert sorted(meshes) == ["/Good", "/Points/Proto"]
    assert meshes["/Points/Proto"].instances.shape[0] == 2
    assert np.isfinite(meshes["/Points/Proto"].instances).all()
    bad = log.bad_input_warnings()
    for text in ("/Bad: its transform is not finite", "/Scaled: its transform is not finite",
                 "/Points/Proto: 1 of 3 instance transforms are not finite; those instances skipped",
                 "/Flat.radius: -1.0 is not a positive, finite number; prim skipped",
                 "/NaN.height: nan is not a non-negative, finite number; prim skipped"):
        assert any(text in w for w in bad), (text, bad)


def test_non_finite_material_values_fall_back_with_a_warning(tmp_path):
    path = write_stage(tmp_path, '''
def Sphere "Ball" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    rel material:binding = </M>
}
def Material "M" {
    token outputs:surface.connect = </M/S.outputs:surface>
    def Shader "S" {
        uniform token info:id = "UsdPreviewSurface"
        color3f inputs:emissiveColor = (1e400, 0, 0)
        color3f inputs:diffuseColor = (0.2, 0.4, 0.6)
        float inputs:roughness = nan
        float inputs:ior = 1e39
        token outputs:surface
    }
}
''')
    material = next(m for m in _scene(path).materials if m.path == "/M")
    assert material.emissive_color == (0.0, 0.0, 0.0) and material.roughness == 0.5
    assert material.ior == 1.5 and material.diffuse_color == pytest.approx((0.2, 0.4, 0.6))
    assert log.bad_input_warnings() == ["/M: emissiveColor, roughness, ior not finite (NaN, infinite "
                                        "or beyond float range); the UsdPreviewSurface default is used"]


def test_non_finite_primvars_are_ignored_with_a_warning(tmp_path):
    path = write_stage(tmp_path, '''
def Mesh "Tri" {
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
    normal3f[] normals = [(0, 0, nan), (0, 0, 1), (0, 0, 1)] (interpolation = "vertex")
    color3f[] primvars:displayColor = [(inf, 0, 0)] (interpolation = "constant")
}
''')
    mesh = _scene(path).meshes[0]
    assert np.isfinite(mesh.normals).all() and np.isfinite(mesh.colors).all()
    np.testing.assert_allclose(mesh.normals, [[0, 0, 1]] * 3, atol=1e-6)
    bad = log.bad_input_warnings()
    assert any("/Tri: primvar normals has NaN or infinite values; ignored" in w for w in bad)
    assert any("/Tri: primvar displayColor has NaN or infinite values; ignored" in w for w in bad)


def test_normals_of_points_near_the_float_limit_stay_finite():
    points = np.array([[-3e38, 0, 0], [3e38, 0, 0], [0, 3e38, 0]], dtype=np.float32)
    normals = smooth_point_normals(points, np.array([[0, 1, 2]]))
    assert np.isfinite(normals).all()


def test_bad_light_radii_are_bad_input(tmp_path):
    path = floor_stage(tmp_path, '''
def SphereLight "Negative" {
    float inputs:radius = -0.5
    float inputs:intensity = 10
    double3 xformOp:translate = (0, 2, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def SphereLight "NaN" {
    float inputs:radius = nan
    double3 xformOp:translate = (0, 2, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
''')
    scene = _scene(path)
    assert [light.path for light in scene.lights] == ["<headlight>"]
    bad = log.bad_input_warnings()
    assert any("/Negative: non-positive radius; light skipped" in w for w in bad)
    assert any("/NaN: non-finite inputs:radius (nan); light skipped" in w for w in bad)


def test_strict_turns_each_of_these_warnings_into_exit_2(render_to, tmp_path):
    path = write_stage(tmp_path, BAD_TRANSFORMS)
    with pytest.raises(InputError, match=r"--strict: /Bad: its transform is not finite"):
        render_to(path, strict=True, resolution="16x16", pipeline="forward")


@pytest.mark.parametrize("override, message", [
    ("lighting.ambient=[.nan, 0, 0]", "--set lighting.ambient=[.nan, 0, 0]: input should be a finite "
                                      "number (got nan)"),
    ("tonemap.exposure=.inf", "--set tonemap.exposure=.inf: input should be a finite number (got inf)"),
    ("lighting.cutoff=-.inf", "--set lighting.cutoff=-.inf: input should be a finite number (got -inf)"),
])
def test_pipeline_floats_refuse_nan_and_inf(override, message):
    with pytest.raises(InputError) as err:
        load_pipeline("deferred_basic", [override])
    assert str(err.value) == message


def test_bad_pixel_aspect_ratio_names_the_settings(tmp_path, render_to):
    path = write_stage(tmp_path, '''
def Cube "Box" {
}
def RenderSettings "Settings" {
    float pixelAspectRatio = -2
}
''')
    with pytest.raises(InputError, match=r"/Settings\.pixelAspectRatio: must be a positive, finite number "
                                         r"\(got -2\.0\)"):
        render_to(path, settings="/Settings", resolution="16x16")
