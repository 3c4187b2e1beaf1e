"""Renders on headless GL (llvmpipe here): closed forms, deferred against forward, AOV files."""

import json
import math

import numpy as np
import OpenImageIO as oiio
import pytest
from helpers.reference import camera_rays, hit_plane_y, hit_sphere, interior, preview_surface
from helpers.stages import DEFAULT_SCENE, floor_stage, preview_material, square_camera, write_stage

from usdrender.output.images import channels_by_name
from usdrender.scene.lights import DEFAULT_CUTOFF, range_window

pytestmark = pytest.mark.gl

RGB = ("R", "G", "B")


@pytest.mark.parametrize("model, ambient", [("preview_surface", "[0, 0, 0]"),
                                           ("blinn_phong", "[0, 0, 0]"),
                                           ("preview_surface", "[0.2, 0.3, 0.4]")])
def test_deferred_equals_forward_on_default_scene(render_to, model, ambient):
    # effects off (pipelines/deferred_basic.yaml): SSAO, SSR and bloom have no forward twin;
    # the shadows filtered in the light loop as forward filters them (the shadow mask against
    # the loop: tests/passes/test_shadows.py), every pixel's own loop as forward's fragments
    # (the half-rate estimate against it: tests/passes/test_shading_rate.py)
    deferred, shadowed = render_to(DEFAULT_SCENE, pipeline="deferred_basic", resolution="160x90",
                                   overrides=[f"lighting.shading_model={model}",
                                              f"lighting.ambient={ambient}",
                                              "lighting.shadow_mask=none", "lighting.shading_rate=full"])
    forward, forward_manifest = render_to(DEFAULT_SCENE, pipeline="forward", resolution="160x90",
                                          overrides=[f"forward.shading_model={model}",
                                                     f"forward.ambient={ambient}"])
    # with every light of the scene casting, through the same maps' code in both paths
    assert shadowed["stats"]["shadows"]["shadowed"] == 4
    assert forward_manifest["stats"]["shadows"]["shadowed"] == 4
    a = channels_by_name(deferred / "beauty.exr", ("R", "G", "B", "A"))
    b = channels_by_name(forward / "beauty.exr", ("R", "G", "B", "A"))
    peak = a[..., :3].max()
    assert peak > 1.0 and (a[..., 3] > 0).mean() > 0.5  # something is lit and covered
    assert np.abs(a - b).max() < 1e-3 * peak


CAMERA = square_camera("(0, 0, 8)")
SUN = '''
def DistantLight "Sun" {
    float inputs:intensity = %s
    bool inputs:normalize = true
    float3 xformOp:rotateXYZ = (-35, 40, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}
'''
SIZE = 96  # closed-form tests use pipelines/deferred_basic.yaml: no ambient, AO, SSR or bloom


def _sun_direction():
    from pxr import Gf

    rot = Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(1, 0, 0), -35)) * \
        Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(0, 1, 0), 40))
    d = rot.TransformDir(Gf.Vec3d(0, 0, -1)).GetNormalized()
    return -np.array(d)  # towards the light


def _sphere_stage(stage_dir, material: str, **inputs):
    body = (CAMERA + SUN % 2.0 + 'def Scope "Looks" {' + preview_material(material, **inputs) + "}\n"
            + f'''def Sphere "Ball" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
    double radius = 1
    double3 xformOp:translate = (0.3, 0.6, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
    rel material:binding = </Looks/{material}>
}}
''')
    return write_stage(stage_dir, body)


def _sphere_geometry():
    origins, dirs = camera_rays(SIZE, SIZE, 50, 24, 24, (0, 0, 8))
    t = hit_sphere(origins, dirs, (0.3, 0.6, 0), 1.0)
    hit = ~np.isnan(t)
    P = origins + dirs * np.nan_to_num(t)[..., None]
    N = (P - np.array([0.3, 0.6, 0])) / 1.0
    return hit, N, -dirs


def test_lambert_sphere_matches_closed_form(render_to, stage_dir):
    stage = _sphere_stage(stage_dir, "Clay", diffuseColor="(0.5, 0.5, 0.5)")
    out, _ = render_to(stage, pipeline="deferred_basic", resolution=f"{SIZE}x{SIZE}",
                       overrides=["lighting.shading_model=blinn_phong",
                                  "lighting.specular_strength=0"])
    hit, N, _ = _sphere_geometry()
    expected = 0.5 * 2.0 * np.maximum(N @ _sun_direction(), 0.0)  # albedo * E * cos
    got = channels_by_name(out / "lighting.exr", RGB)
    alpha = channels_by_name(out / "lighting.exr", ("A",))[..., 0]
    np.testing.assert_array_equal(alpha[interior(hit)], 1.0)
    assert alpha[interior(~hit)].max() == 0.0  # same silhouette: not flipped, not shifted
    inside = interior(hit)
    err = np.abs(got[inside] - expected[inside][:, None])
    assert err.mean() < 1e-3 and err.max() < 5e-3


@pytest.mark.parametrize("inputs", [
    {"diffuseColor": "(0.6, 0.3, 0.1)", "roughness": 0.4},
    {"diffuseColor": "(0.9, 0.7, 0.3)", "metallic": 1, "roughness": 0.35},
    {"diffuseColor": "(0.1, 0.4, 0.2)", "useSpecularWorkflow": 1,
     "specularColor": "(0.3, 0.2, 0.1)", "roughness": 0.5},
    {"diffuseColor": "(0.2, 0.2, 0.7)", "roughness": 0.6, "clearcoat": 1,
     "clearcoatRoughness": 0.3, "ior": 1.8},
], ids=["dielectric", "metal", "specular_workflow", "clearcoat"])
def test_preview_surface_sphere_matches_the_specified_brdf(render_to, stage_dir, inputs):
    stage = _sphere_stage(stage_dir, "M", **inputs)
    out, _ = render_to(stage, pipeline="deferred_basic", resolution=f"{SIZE}x{SIZE}")
    hit, N, V = _sphere_geometry()
    L = np.broadcast_to(_sun_direction(), N.shape)
    kwargs = {
        "diffuse": [float(c) for c in inputs["diffuseColor"].strip("()").split(",")],
        "metallic": float(inputs.get("metallic", 0)),
        "roughness": float(inputs.get("roughness", 0.5)),
        "ior": float(inputs.get("ior", 1.5)),
        "specular_workflow": bool(inputs.get("useSpecularWorkflow", 0)),
        "clearcoat": float(inputs.get("clearcoat", 0)),
        "clearcoat_roughness": float(inputs.get("clearcoatRoughness", 0.01)),
    }
    if "specularColor" in inputs:
        kwargs["specular_color"] = [float(c) for c in inputs["specularColor"].strip("()").split(",")]
    expected = preview_surface(N, V, L, 2.0, **kwargs)
    got = channels_by_name(out / "lighting.exr", RGB)
    inside = interior(hit, margin=2)
    err = np.abs(got[inside] - expected[inside])
    peak = expected[inside].max()
    assert err.mean() < 5e-4 * peak and err.max() < 1.5e-2 * peak


def test_sphere_light_on_floor_matches_inverse_square(render_to, stage_dir):
    stage = floor_stage(stage_dir, '''
def SphereLight "Bulb" {
    float inputs:radius = 0.1
    float inputs:intensity = 400
    double3 xformOp:translate = (0.5, 1.5, -0.25)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
''')
    out, manifest = render_to(stage, pipeline="deferred_basic", resolution=f"{SIZE}x{SIZE}",
                              overrides=["lighting.shading_model=blinn_phong",
                                         "lighting.specular_strength=0",
                                         "lighting.shading_rate=full"])  # the closed form to 2e-3
    P = channels_by_name(out / "position.exr", ("P.x", "P.y", "P.z"))
    covered = channels_by_name(out / "lighting.exr", ("A",))[..., 0] > 0
    assert covered.all()  # the floor fills the view
    to_light = np.array([0.5, 1.5, -0.25]) - P
    d2 = np.sum(to_light * to_light, axis=-1)
    intensity = 400 * math.pi * 0.1**2  # I = L pi r^2
    r2 = intensity / DEFAULT_CUTOFF  # the light's range: I / R^2 = cutoff
    expected = 0.5 * intensity * (to_light[..., 1] / np.sqrt(d2)) / d2 * range_window(d2, r2)
    got = channels_by_name(out / "lighting.exr", RGB)
    np.testing.assert_allclose(got, np.repeat(expected[..., None], 3, -1), rtol=2e-3)
    # and the position AOV itself is the floor seen from above: y = 0, x/z from the rays
    origins, dirs = camera_rays(SIZE, SIZE, 50, 24, 24, (0, 6, 0))
    dirs = dirs @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)  # rotateX(-90)
    t = hit_plane_y(origins, dirs)
    np.testing.assert_allclose(P, origins + dirs * t[..., None], atol=2e-4)


def test_aov_files_channels_and_metadata(render_to):
    out, manifest = render_to(DEFAULT_SCENE, resolution="64x36")
    names = {f["file"] for f in manifest["files"]}
    assert names == {"depth.exr", "normal.exr", "albedo.exr", "material.exr", "position.exr",
                     "lighting.exr", "ssao.exr", "ssr.exr", "bloom.exr", "beauty.exr", "beauty.png",
                     "render.json"}
    assert sorted(p.name for p in out.iterdir()) == sorted(names)  # no temporaries left
    on_disk = json.loads((out / "render.json").read_text())
    assert on_disk["resolution"] == [64, 36] and on_disk["stats"]["gbuffer_bytes_per_pixel"] == 20
    ran = [p for p in on_disk["pipeline"]["passes"] if p not in on_disk["pipeline"]["culled"]]
    assert list(on_disk["timings_ms"]["passes"]) == ran and on_disk["pipeline"]["culled"] == ["ids", "motion"]
    assert "llvmpipe" in on_disk["gl_renderer"] or on_disk["gl_renderer"]
    expected = {"depth.exr": (("Z",), "float"), "position.exr": (("P.x", "P.y", "P.z"), "float"),
                "normal.exr": (("N.x", "N.y", "N.z"), "half"),
                "beauty.exr": (("A", "B", "G", "R"), "half")}
    for name, (channels, kind) in expected.items():
        spec = oiio.ImageInput.open(str(out / name)).spec()
        assert tuple(sorted(spec.channelnames)) == tuple(sorted(channels))
        assert str(spec.format) == kind
        assert spec.getattribute("compression") == "zip"

    # worldtoNDC takes each pixel's world position back to that pixel's centre
    spec = oiio.ImageInput.open(str(out / "position.exr")).spec()
    w2c = np.array(spec.getattribute("worldtocamera")).reshape(4, 4)
    np.testing.assert_allclose(w2c, np.array(manifest["camera"]["world_to_camera"]), atol=1e-6)
    w2ndc = np.array(spec.getattribute("worldtoNDC")).reshape(4, 4)
    P = channels_by_name(out / "position.exr", ("P.x", "P.y", "P.z"))
    Z = channels_by_name(out / "depth.exr", ("Z",))[..., 0]
    covered = Z > 0
    homog = np.concatenate([P, np.ones_like(P[..., :1])], -1)
    ndc = homog @ w2ndc
    ndc = ndc[..., :2] / ndc[..., 3:4]
    ys, xs = np.mgrid[0:36, 0:64]
    np.testing.assert_allclose(ndc[covered][:, 0], ((xs + 0.5) / 64)[covered], atol=1e-3)
    np.testing.assert_allclose(ndc[covered][:, 1], ((ys + 0.5) / 36)[covered], atol=1e-3)
    # depth is the camera-space distance along the view axis
    cam = homog @ w2c
    np.testing.assert_allclose(Z[covered], -cam[..., 2][covered], rtol=1e-4)
    N = channels_by_name(out / "normal.exr", ("N.x", "N.y", "N.z"))
    np.testing.assert_allclose(np.linalg.norm(N[covered], axis=-1), 1.0, atol=2e-3)


def test_beauty_png_is_ocio_of_tonemapped_beauty_exr(render_to):
    import PyOpenColorIO as ocio

    out, manifest = render_to(DEFAULT_SCENE, resolution="96x54", overrides=["tonemap.exposure=0.5"])
    hdr = channels_by_name(out / "beauty.exr", RGB)
    mapped = hdr * 2**0.5
    mapped = np.ascontiguousarray(mapped / (mapped + 1.0), dtype=np.float32)
    colour = manifest["colour"]
    assert colour["config"] == "ocio://default" and colour["view"] == "Un-tone-mapped"
    cfg = ocio.Config.CreateFromFile(colour["config"])
    cpu = cfg.getProcessor(ocio.DisplayViewTransform(
        src=colour["working_space"], display=colour["display"], view=colour["view"])
    ).getDefaultCPUProcessor()
    cpu.applyRGB(mapped)
    expected = np.clip(np.rint(mapped * 255), 0, 255)
    png = oiio.ImageInput.open(str(out / "beauty.png"))
    got = png.read_image(format="uint8").astype(float)
    png.close()
    assert got.shape == (54, 96, 3)
    assert np.abs(got - expected).max() <= 1.0
    assert got.mean() > 20  # not black


def test_ocio_env_config_and_view_selection(render_to, tmp_path, monkeypatch):
    monkeypatch.setenv("OCIO", "ocio://studio-config-latest")
    out, manifest = render_to(DEFAULT_SCENE, resolution="32x18", view="Raw")
    assert manifest["colour"]["config"] == "ocio://studio-config-latest"
    assert manifest["colour"]["view"] == "Raw"
    out, manifest = render_to(DEFAULT_SCENE, resolution="32x18", overrides=["tonemap.operator=none"])
    import PyOpenColorIO as ocio

    cfg = ocio.Config.CreateFromFile("ocio://studio-config-latest")
    assert manifest["colour"]["view"] == cfg.getDefaultView(manifest["colour"]["display"])


def test_failed_write_leaves_no_files(render_to, tmp_path, monkeypatch):
    import usdrender.output.writer as render_module

    calls = {"n": 0}
    real = render_module.write_exr

    def flaky(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            raise OSError("disk full")
        return real(*args, **kwargs)

    monkeypatch.setattr(render_module, "write_exr", flaky)
    with pytest.raises(render_module.WriteError, match="disk full"):  # named, exit 2
        render_to(DEFAULT_SCENE, resolution="32x18")
    leftovers = [p for p in tmp_path.rglob("*") if p.is_file()]
    assert leftovers == []


def _camera_stage(stage_dir, camera_attrs: str):
    body = f'''
def Camera "Cam" {{
    {camera_attrs}
    double3 xformOp:translate = (0, 0, 6)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
def Cube "Box" {{
    double size = 3
}}
def DistantLight "Sun" {{
    float inputs:intensity = 2
    bool inputs:normalize = true
}}
'''
    return write_stage(stage_dir, body)


def test_camera_exposure_scales_the_image(render_to, stage_dir):
    plain, _ = render_to(_camera_stage(stage_dir, ""), resolution="32x32",
                         pipeline="deferred_basic")
    brighter, _ = render_to(_camera_stage(stage_dir, "float exposure = 1.5"), resolution="32x32",
                            pipeline="deferred_basic")
    a = channels_by_name(plain / "beauty.exr", RGB)
    b = channels_by_name(brighter / "beauty.exr", RGB)
    covered = a.max(-1) > 0
    np.testing.assert_allclose(b[covered], a[covered] * 2**1.5, rtol=2e-3)


def test_camera_clipping_planes_cut_geometry(render_to, stage_dir):
    # camera-space plane x >= 0: the left half of the image is cut away
    out, _ = render_to(_camera_stage(stage_dir, "float4[] clippingPlanes = [(1, 0, 0, 0)]"),
                       resolution="32x32")
    alpha = channels_by_name(out / "beauty.exr", ("A",))[..., 0]
    assert alpha[:, :15].max() == 0 and alpha[8:24, 17:24].min() == 1


def test_time_sampled_camera_and_light(render_to, stage_dir):
    body = '''
def Camera "Cam" {
    float focalLength.timeSamples = { 1: 25, 2: 100 }
    double3 xformOp:translate = (0, 0, 10)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Cube "Box" {
}
def DistantLight "Sun" {
    float inputs:intensity.timeSamples = { 1: 1, 2: 4 }
    bool inputs:normalize = true
}
'''
    out, manifest = render_to(write_stage(stage_dir, body), resolution="32x32", frames="1,2",
                              pipeline="deferred_basic")
    one = channels_by_name(out / "beauty.0001.exr", ("R", "A"))
    two = channels_by_name(out / "beauty.0002.exr", ("R", "A"))
    assert (two[..., 1] > 0).sum() > 10 * (one[..., 1] > 0).sum()  # 4x focal length zooms in
    assert two[16, 16, 0] == pytest.approx(4 * one[16, 16, 0], rel=2e-3)
    assert manifest["frames"][1]["camera"]["focal_length"] == 100
