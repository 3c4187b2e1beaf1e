"""Scene extraction without GL: materials, lights, cameras, transforms, metadata, errors."""

import math

import numpy as np
import pytest
from helpers.assets import SHARED_ASSETS
from helpers.stages import DEFAULT_SCENE, default_scene_extracted, write_stage
from pxr import Gf, Usd, UsdGeom

from usdrender.errors import InputError
from usdrender.scene import DISTANT, SPHERE, extract_scene, open_stage, resolve_time
from usdrender.scene.camera import conformed_apertures, framing_camera, projection_matrix, view_matrix
from usdrender.scene.lights import blackbody_rgb
from usdrender.scene.types import RECT

QUAD = '''
def Mesh "Quad" {
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
    %s
}
'''


def _scene(path, **kwargs):
    stage = open_stage(str(path))
    return extract_scene(stage, resolve_time(stage, kwargs.pop("time", None)), stage_path=str(path),
                         **kwargs)


def test_default_scene_has_materials_lights_and_camera():
    scene = default_scene_extracted()  # shared with test_extraction_unchanged
    assert scene.camera.path == "/World/Camera"
    assert {light.kind for light in scene.lights} == {DISTANT, SPHERE, RECT}
    by_path = {m.path: m for m in scene.materials}
    gold = by_path["/World/Looks/Gold"]
    assert gold.metallic == 1.0 and gold.roughness == pytest.approx(0.3)
    green = by_path["/World/Looks/GreenSpecular"]
    assert green.use_specular_workflow and green.specular_color == pytest.approx((0.25,) * 3)
    blue = by_path["/World/Looks/GlossyBlue"]
    assert blue.clearcoat == 1.0 and blue.ior == 1.5  # ior from the spec fallback
    assert scene.metadata["up_axis"] == "Y" and scene.metadata["meters_per_unit"] == 1.0


def test_material_interface_connection_and_display_color(stage_dir):
    body = '''
def Scope "Looks" {
    def Material "Iface" {
        color3f inputs:tint = (0.1, 0.2, 0.3)
        token outputs:surface.connect = </Looks/Iface/Surface.outputs:surface>
        def Shader "Surface" {
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor.connect = </Looks/Iface.inputs:tint>
            token outputs:surface
        }
    }
}
def Xform "A" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    rel material:binding = </Looks/Iface>
''' + QUAD % "" + '''}
def Xform "B" {
''' + QUAD % 'color3f[] primvars:displayColor = [(0.9, 0.1, 0.1)]' + "}\n"
    scene = _scene(write_stage(stage_dir, body))
    a, b = sorted(scene.meshes, key=lambda m: m.path)
    assert scene.materials[a.groups[0].material].diffuse_color == pytest.approx((0.1, 0.2, 0.3))
    assert b.groups[0].material == 0  # the displayColor material: diffuseColor from the vertex colour
    np.testing.assert_allclose(b.colors, [[0.9, 0.1, 0.1, 1.0]] * 4, atol=1e-6)


def test_world_transforms_compose(stage_dir):
    body = '''
def Xform "Parent" {
    double3 xformOp:translate = (1, 2, 3)
    double3 xformOp:scale = (2, 2, 2)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"]
    def Xform "Child" {
        double3 xformOp:translate = (1, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
''' + QUAD % "" + "}\n}\n"
    scene = _scene(write_stage(stage_dir, body))
    world = scene.meshes[0].world
    # local (1, 1, 0) -> child (2, 1, 0) -> scaled (4, 2, 0) -> translated (5, 4, 3)
    np.testing.assert_allclose(np.array([1, 1, 0, 1]) @ world, [5, 4, 3, 1])
    np.testing.assert_allclose(scene.bounds[0], [1, 0, 3])
    np.testing.assert_allclose(scene.bounds[1], [5, 4, 3])


def test_invisible_and_guide_prims_are_skipped(stage_dir):
    body = ('def Xform "Hidden" {\n token visibility = "invisible"\n' + QUAD % "" + "}\n"
            'def Xform "Guide" {\n uniform token purpose = "guide"\n' + QUAD % "" + "}\n"
            'def Xform "Shown" {\n' + QUAD % "" + "}\n")
    scene = _scene(write_stage(stage_dir, body))
    assert [m.path for m in scene.meshes] == ["/Shown/Quad"]


def _light_stage(stage_dir, light: str):
    return _scene(write_stage(stage_dir, QUAD % "" + light)).lights[0]


def test_sphere_light_becomes_point_light_of_equivalent_intensity(stage_dir):
    light = _light_stage(stage_dir, '''
def SphereLight "L" {
    float inputs:radius = 0.5
    float inputs:intensity = 10
    float inputs:exposure = 1
    color3f inputs:color = (1, 0.5, 0.25)
    double3 xformOp:translate = (0, 0, 4)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}''')
    assert light.kind == SPHERE
    assert light.position == pytest.approx((0, 0, 4))
    # radiance L = 10 * 2^1; a sphere of radius r seen from outside acts as I = L * pi r^2
    assert light.radiant == pytest.approx(20 * math.pi * 0.25)
    assert light.color == pytest.approx((1, 0.5, 0.25))


def test_normalized_sphere_light_intensity_does_not_depend_on_radius(stage_dir):
    values = []
    for radius in (0.1, 2.0):
        light = _light_stage(stage_dir, f'''
def SphereLight "L" {{
    float inputs:radius = {radius}
    float inputs:intensity = 8
    bool inputs:normalize = true
}}''')
        values.append(light.radiant)
    assert values == pytest.approx([2.0, 2.0])  # L / (4 pi r^2) * pi r^2 = L / 4


def test_distant_light_direction_and_irradiance(stage_dir):
    light = _light_stage(stage_dir, '''
def DistantLight "Sun" {
    float inputs:intensity = 3
    float inputs:angle = 10
    float xformOp:rotateX = -90
    uniform token[] xformOpOrder = ["xformOp:rotateX"]
}''')
    assert light.kind == DISTANT
    assert light.direction == pytest.approx((0, -1, 0), abs=1e-9)  # -Z rotated to straight down
    assert light.radiant == pytest.approx(3 * math.pi * math.sin(math.radians(5)) ** 2)
    normalized = _light_stage(stage_dir, '''
def DistantLight "Sun" {
    float inputs:intensity = 3
    float inputs:angle = 10
    bool inputs:normalize = true
}''')
    assert normalized.radiant == pytest.approx(3.0)


def test_color_temperature_uses_planckian_locus():
    warm, cool = np.array(blackbody_rgb(2700.0)), np.array(blackbody_rgb(10000.0))
    for rgb in (warm, cool):
        assert float(rgb @ [0.2126, 0.7152, 0.0722]) == pytest.approx(1.0)
    assert warm[0] > warm[2] and cool[2] > cool[0]
    # 6500 K on the Planckian locus is close to, but not exactly, D65 white
    np.testing.assert_allclose(blackbody_rgb(6504.0), [1, 1, 1], atol=0.05)


def test_no_lights_gives_headlight_with_warning(stage_dir, capsys):
    scene = _scene(write_stage(stage_dir, QUAD % ""))
    assert [light.path for light in scene.lights] == ["<headlight>"]
    assert "no lights" in capsys.readouterr().err
    forced = _scene(DEFAULT_SCENE, force_headlight=True)
    assert forced.lights[-1].path == "<headlight>" and len(forced.lights) == 5


def _gf_projection(cam_prim, aspect):
    gf = UsdGeom.Camera(cam_prim).GetCamera(Usd.TimeCode.Default())
    frustum = gf.frustum
    # Gf.Camera with CameraUtilFit-style conform done by hand
    h, v = gf.horizontalAperture, gf.verticalAperture
    if aspect > h / v:
        gf.horizontalAperture = v * aspect
    else:
        gf.verticalAperture = h / aspect
    frustum = gf.frustum
    return np.array(frustum.ComputeProjectionMatrix()).T  # to column-vector convention


@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
@pytest.mark.parametrize("aspect", [16 / 9, 1.0, 0.5])
def test_projection_matches_gf_camera(stage_dir, projection, aspect):
    body = QUAD % "" + f'''
def Camera "Cam" {{
    token projection = "{projection}"
    float focalLength = 35
    float horizontalAperture = 30
    float verticalAperture = 20
    float horizontalApertureOffset = 3
    float verticalApertureOffset = -2
    float2 clippingRange = (0.5, 50)
    double3 xformOp:translate = (0, 0, 10)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}'''
    path = write_stage(stage_dir, body)
    scene = _scene(path)
    ours = projection_matrix(scene.camera, aspect)
    stage = Usd.Stage.Open(str(path))
    gf = _gf_projection(stage.GetPrimAtPath("/Cam"), aspect)
    # Gf uses GL's [-1, 1] depth; ours is reversed Z in [0, 1]: compare x, y, w rows, and depth
    np.testing.assert_allclose(ours[[0, 1, 3]], gf[[0, 1, 3]], rtol=1e-6, atol=1e-9)
    for z in (-0.5, -5.0, -50.0):
        clip = ours @ [0.3, 0.2, z, 1.0]
        gl = gf @ [0.3, 0.2, z, 1.0]
        assert clip[2] / clip[3] == pytest.approx(1 - (gl[2] / gl[3] + 1) / 2, abs=1e-6)


def test_conform_grows_one_aperture():
    from usdrender.scene.types import Camera

    cam = Camera("/c", np.eye(4), horizontal_aperture=36, vertical_aperture=24)
    assert conformed_apertures(cam, 2.0) == pytest.approx((48, 24))
    assert conformed_apertures(cam, 1.0) == pytest.approx((36, 36))


@pytest.mark.parametrize("policy, wide, tall", [
    ("expandAperture", (48, 24), (36, 36)),
    ("cropAperture", (36, 18), (24, 24)),
    ("adjustApertureWidth", (48, 24), (24, 24)),
    ("adjustApertureHeight", (36, 18), (36, 36)),
    ("adjustPixelAspectRatio", (36, 24), (36, 24)),
])
def test_usdrender_conform_policies(policy, wide, tall):
    from usdrender.scene.types import Camera

    cam = Camera("/c", np.eye(4), horizontal_aperture=36, vertical_aperture=24)
    assert conformed_apertures(cam, 2.0, policy) == pytest.approx(wide)
    assert conformed_apertures(cam, 1.0, policy) == pytest.approx(tall)


@pytest.mark.parametrize("up", ["Y", "Z"])
def test_framing_camera_sees_all_bounds(up):
    lo, hi = np.array([-1.0, 2.0, -3.0]), np.array([4.0, 5.0, 1.0])
    cam = framing_camera(lo, hi, up)
    vp = projection_matrix(cam, 1.5) @ view_matrix(cam)
    corners = np.array([[x, y, z, 1] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    clip = corners @ vp.T
    ndc = clip[:, :3] / clip[:, 3:]
    assert np.all(np.abs(ndc[:, :2]) <= 1.0) and np.all((ndc[:, 2] > 0) & (ndc[:, 2] < 1))
    up_world = np.array([0, 0, 1.0]) if up == "Z" else np.array([0, 1.0, 0])
    assert cam.world[1, :3] @ up_world == pytest.approx(1.0)  # camera +Y is the stage up axis


def test_up_axis_z_kept_in_metadata(stage_dir):
    scene = _scene(write_stage(stage_dir, QUAD % "", up_axis="Z"))
    assert scene.metadata["up_axis"] == "Z"


def test_camera_by_name_and_path_and_unknown(stage_dir):
    body = QUAD % "" + 'def Xform "Rig" {\n def Camera "Hero" {\n }\n}\ndef Camera "Other" {\n}\n'
    path = write_stage(stage_dir, body)
    assert _scene(path).camera.path == "/Rig/Hero"
    assert _scene(path, camera="Other").camera.path == "/Other"
    assert _scene(path, camera="/Rig/Hero").camera.path == "/Rig/Hero"
    with pytest.raises(InputError, match="--camera /Nope: no UsdGeomCamera"):
        _scene(path, camera="/Nope")
    with pytest.raises(InputError, match="--camera nope: no camera of that name"):
        _scene(path, camera="nope")


def test_time_samples_are_read_at_the_requested_time(stage_dir):
    body = '''
def Xform "X" {
    double3 xformOp:translate.timeSamples = { 1: (0, 0, 0), 10: (9, 0, 0) }
    uniform token[] xformOpOrder = ["xformOp:translate"]
''' + QUAD % "" + "}\n"
    path = write_stage(stage_dir, body)
    assert _scene(path, time=10.0).meshes[0].world[3, 0] == pytest.approx(9.0)
    assert _scene(path, time=4.0).meshes[0].world[3, 0] == pytest.approx(3.0)


def test_missing_broken_and_empty_stages(stage_dir):
    with pytest.raises(InputError, match="no such stage file"):
        open_stage(str(stage_dir / "missing.usda"))
    broken = stage_dir / "broken.usda"
    broken.write_text("#usda 1.0\ndef Xform \"A\" {\n  this is not usd\n")
    with pytest.raises(InputError, match="broken.usda: cannot open stage"):
        open_stage(str(broken))
    empty = write_stage(stage_dir, 'def Xform "Nothing" {}\n', name="empty.usda")
    with pytest.raises(InputError, match="empty.usda: stage has no renderable geometry"):
        _scene(empty)


@pytest.mark.assets
@pytest.mark.parametrize("name", ["meshes/5_face/5_face.usda", "meshes/normals_types/normalsTypes.usda",
                                  "meshes/mixed_faceVertexCounts/mixed.usda",
                                  "meshes/doubleSided/doubleSided_quad.usda"])
def test_usd_wg_mesh_schema_tests_extract(name):
    path = SHARED_ASSETS / "usd-wg" / "schemaTests" / "usdGeom" / name
    scene = _scene(path)
    assert scene.triangle_count > 0
    for mesh in scene.meshes:
        assert np.isfinite(mesh.normals).all()
        np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-5)
        assert mesh.indices.max() < mesh.positions.shape[0]


def test_gf_matrix_conventions_match():
    # USD row-vector matrices: p' = p @ M; our view matrix is column-vector: p' = V @ p
    m = Gf.Matrix4d().SetTranslate(Gf.Vec3d(1, 2, 3))
    p = np.array([1.0, 1.0, 1.0, 1.0]) @ np.array(m)
    assert p.tolist() == [2, 3, 4, 1]


NAMED_QUAD = '''
def Mesh "%s" {
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    uniform token subdivisionScheme = "none"%s
}
'''


def test_unsupported_prim_types_are_skipped_with_one_warning_per_type(stage_dir):
    from usdrender import log

    body = (NAMED_QUAD % ("Quad", "") + '''
def NurbsCurves "HairA" {
    int[] curveVertexCounts = [2]
    point3f[] points = [(0, 0, 0), (0, 1, 0)]
}
def NurbsCurves "HairB" {
    int[] curveVertexCounts = [2]
    point3f[] points = [(1, 0, 0), (1, 1, 0)]
}
def NurbsPatch "Sheet" {
    point3f[] points = [(0, 0, 1)]
}
''')
    stage = open_stage(str(write_stage(stage_dir, body)))
    log.take_warnings()
    scene = extract_scene(stage, resolve_time(stage, None))
    warnings = log.take_warnings()
    assert [m.path for m in scene.meshes] == ["/Quad"]
    assert sum("2 NurbsCurves prim(s) skipped" in w for w in warnings) == 1
    assert sum("1 NurbsPatch prim(s) skipped" in w for w in warnings) == 1


def test_authored_extent_is_not_trusted(stage_dir):
    """A wrong extent (authored, stale) does not move the computed bounds or the framing."""
    stage = open_stage(str(write_stage(stage_dir, NAMED_QUAD % (
        "Quad", "\n    float3[] extent = [(-100, -100, -100), (-90, -90, -90)]"))))
    lo, hi = extract_scene(stage, resolve_time(stage, None)).bounds
    np.testing.assert_allclose(lo, [0, 0, 0], atol=1e-6)
    np.testing.assert_allclose(hi, [1, 1, 0], atol=1e-6)


def test_point_instancer_velocities_are_ignored(stage_dir):
    """Instances sit at their authored positions at every time, whatever their velocities."""
    body = '''
def PointInstancer "Field" {
    rel prototypes = [</Field/Protos/Quad>]
    int[] protoIndices = [0, 0]
    point3f[] positions = [(0, 0, 0), (5, 0, 0)]
    vector3f[] velocities = [(100, 0, 0), (0, 100, 0)]
    def Scope "Protos" {''' + NAMED_QUAD % ("Quad", "") + '''
    }
}
'''
    stage = open_stage(str(write_stage(stage_dir, body)))
    stage.SetTimeCodesPerSecond(24)
    for time in (Usd.TimeCode.Default(), Usd.TimeCode(3.5)):
        (mesh,) = extract_scene(stage, time).meshes
        np.testing.assert_allclose(mesh.instances[:, 3, :3], [[0, 0, 0], [5, 0, 0]], atol=1e-6)


def test_usdc_and_usda_read_the_same(tmp_path):
    """The crate format reads to the same scene as the text format."""
    usda = open_stage(str(DEFAULT_SCENE))
    usdc_path = tmp_path / "default.usdc"
    assert usda.Export(str(usdc_path))
    usdc = open_stage(str(usdc_path))
    a = extract_scene(usda, resolve_time(usda, None))
    b = extract_scene(usdc, resolve_time(usdc, None))
    assert [m.path for m in a.meshes] == [m.path for m in b.meshes]
    for ma, mb in zip(a.meshes, b.meshes, strict=True):
        np.testing.assert_array_equal(ma.positions, mb.positions)
        np.testing.assert_array_equal(ma.indices, mb.indices)
    np.testing.assert_array_equal(a.lights.radiant, b.lights.radiant)
