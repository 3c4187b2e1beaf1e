"""DomeLights as image-based lighting, rendered on GL: closed forms (a constant dome, a half-white
dome), the split sum against a numpy Monte Carlo of the same BRDF, orientation (a turned dome,
the background), several domes, AO, bad input, and the prefilter made once per render."""

import json
import math

import numpy as np
import pytest
from helpers.latlong import guide_latlong, smooth_colour
from helpers.reference import camera_rays, hit_sphere, interior
from helpers.stages import preview_material, square_camera, write_stage

from usdrender.errors import InputError
from usdrender.output.images import channels_by_name, write_exr

pytestmark = pytest.mark.gl

RGB = ("R", "G", "B")
SIZE = 48
CAMERA = square_camera("(0, 0, 8)")
LAMBERT = ["lighting.shading_model=blinn_phong", "lighting.specular_strength=0"]


def write_env(folder, name, pixels):
    write_exr(folder / name, np.asarray(pixels, np.float32), RGB, "float")


def dome(file=None, extra="", name="Sky", schema="DomeLight"):
    texture = f"asset inputs:texture:file = @{file}@" if file else ""
    return f'def {schema} "{name}" {{\n    {texture}\n    {extra}\n}}\n'


def sphere_stage(folder, domes, material="M", camera=CAMERA, name="stage.usda", **inputs):
    inputs = inputs or {"diffuseColor": "(0.8, 0.6, 0.4)"}
    body = (camera + 'def Scope "Looks" {' + preview_material(material, **inputs) + "}\n" + f'''
def Sphere "Ball" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
    double radius = 1
    rel material:binding = </Looks/{material}>
}}
''' + domes)
    return write_stage(folder, body, name)


def sphere_pixels(size=SIZE, margin=1):
    """Interior pixels of the unit sphere at the origin seen by CAMERA: mask, normals, view."""
    origins, dirs = camera_rays(size, size, 50, 24, 24, (0, 0, 8))
    t = hit_sphere(origins, dirs, (0, 0, 0), 1.0)
    hit = ~np.isnan(t)
    N = origins + dirs * np.nan_to_num(t)[..., None]
    return interior(hit, margin), hit, N, -dirs


def lighting(out):
    return channels_by_name(out / "lighting.exr", RGB), channels_by_name(out / "lighting.exr", ("A",))[..., 0]


# -- closed forms ---------------------------------------------------------------------------------

@pytest.mark.parametrize("extra, radiance", [
    ("float inputs:intensity = 2\n    float inputs:exposure = -1\n    color3f inputs:color = (0.5, 0.25, 1)",
     (0.5, 0.25, 1.0)),
    ("bool inputs:enableColorTemperature = true\n    float inputs:colorTemperature = 3000", None),
])
def test_constant_dome_lights_lambert_to_albedo_times_radiance(render_to, stage_dir, extra, radiance):
    from usdrender.scene.lights import blackbody_rgb

    radiance = np.asarray(radiance or blackbody_rgb(3000.0))
    out, manifest = render_to(sphere_stage(stage_dir, dome(extra=extra)), pipeline="deferred_basic",
                              resolution=f"{SIZE}x{SIZE}", overrides=LAMBERT)
    assert not manifest["warnings"]
    got, alpha = lighting(out)
    inside, hit, _, _ = sphere_pixels()
    albedo = np.array([0.8, 0.6, 0.4])
    np.testing.assert_allclose(got[inside], np.broadcast_to(albedo * radiance, got[inside].shape),
                               rtol=3e-3)
    # the background is the dome itself, and alpha stays coverage
    np.testing.assert_allclose(got[~hit], np.broadcast_to(radiance, got[~hit].shape), rtol=2e-3)
    assert alpha[~hit].max() == 0.0 and alpha[inside].min() == 1.0


def test_half_white_dome_with_a_bright_horizon_against_integrated_irradiance(render_to, stage_dir):
    env = np.zeros((32, 64, 3))
    env[:16] = 1.5  # the upper hemisphere
    env[13:16] = 6.0  # a bright band above a hard horizon: 9 SH coefficients ring by 4 % here
    write_env(stage_dir, "half.exr", env)
    out, _ = render_to(sphere_stage(stage_dir, dome("half.exr")), pipeline="deferred_basic",
                       resolution=f"{SIZE}x{SIZE}", overrides=LAMBERT)
    got, _ = lighting(out)
    inside, _, N, _ = sphere_pixels()
    n = N[inside]
    # numpy integration of L max(n.l, 0) over the texture's texels (exact texel solid angles)
    d = guide_latlong(64, 32, lambda x: x).reshape(-1, 3)
    edges = np.pi / 2 - np.pi * np.arange(33) / 32
    omega = np.repeat((np.sin(edges[:-1]) - np.sin(edges[1:])) * 2 * np.pi / 64, 64)
    E = np.maximum(n @ d.T, 0.0) @ (env.reshape(-1, 3)[:, 0] * omega)
    expected = np.array([0.8, 0.6, 0.4]) / np.pi * E[:, None]
    err = np.abs(got[inside] - expected) / expected
    assert err.max() < 4e-3 and err.mean() < 1e-3, (err.max(), err.mean())


# -- the split sum against Monte Carlo ------------------------------------------------------------

def _frame(n):
    up = np.where(np.abs(n[:, 1:2]) < 0.999, [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]])
    t = np.cross(up, n)
    t /= np.linalg.norm(t, axis=-1, keepdims=True)
    return t, np.cross(n, t)


def _points(count):
    i = np.arange(count)
    golden = (np.sqrt(5.0) - 1.0) / 2.0
    return (i + 0.5) / count, (i * golden) % 1.0


def monte_carlo(N, V, radiance, albedo, roughness, metallic=0.0, ior=1.5, specular=None,
                coat=0.0, coat_roughness=0.01, samples=1024):
    """Radiance towards V of the specification's UsdPreviewSurface (normalized GGX without
    epsilon, as usdrender/gpu/brdf_lut.py integrates it) under the environment ``radiance(d)``, per pixel: the
    specular lobes by GGX importance sampling, the diffuse by cosine sampling."""
    albedo = np.asarray(albedo, float)
    R = (1 - ior) / (1 + ior)
    if specular is not None:
        f0, f90, diffuse = np.asarray(specular, float), np.ones(3), albedo / np.pi
    else:
        spec = (1 - metallic) + metallic * albedo
        f0, f90 = (1 - metallic) * R * R * spec + metallic * spec, spec
        diffuse = albedo / np.pi * (1 - metallic)
    T, B = _frame(N)
    x1, x2 = _points(samples)
    nv = np.sum(N * V, -1)[:, None]

    def lobe(r, lf0, lf90):
        a2 = r ** 4
        cos_h = np.sqrt((1 - x1) / (1 + (a2 - 1) * x1))
        sin_h = np.sqrt(1 - cos_h ** 2)
        phi = 2 * np.pi * x2
        H = (T[:, None] * (sin_h * np.cos(phi))[None, :, None] +
             B[:, None] * (sin_h * np.sin(phi))[None, :, None] + N[:, None] * cos_h[None, :, None])
        vh = np.sum(V[:, None] * H, -1)
        L = 2 * vh[..., None] * H - V[:, None]
        nl = np.sum(N[:, None] * L, -1)
        k = r * r / 2
        G = (nv / (nv * (1 - k) + k)) * (np.maximum(nl, 0) / (np.maximum(nl, 0) * (1 - k) + k))
        w = np.where(nl > 0, G * vh / (nv * cos_h[None]), 0.0)  # f n.l / pdf: D and 4 n.l cancel
        F = lf0 + (lf90 - lf0) * (np.clip(1 - vh, 0, 1) ** 5)[..., None]
        return np.mean(w[..., None] * F * radiance(L), axis=1)

    out = lobe(max(roughness, 1e-3), f0, f90)
    if coat > 0:
        out = out + coat * lobe(max(coat_roughness, 1e-3), np.full(3, R * R), np.ones(3))
    r = np.sqrt(x1)
    local = np.stack([r * np.cos(2 * np.pi * x2), r * np.sin(2 * np.pi * x2), np.sqrt(1 - x1)], -1)
    L = (T[:, None] * local[None, :, 0:1] + B[:, None] * local[None, :, 1:2] +
         N[:, None] * local[None, :, 2:3])
    H = L + V[:, None]
    H /= np.linalg.norm(H, axis=-1, keepdims=True)
    fc = (np.clip(1 - np.sum(V[:, None] * H, -1), 0, 1) ** 5)[..., None]
    out = out + np.pi * np.mean(diffuse * (1 - (f0 + (f90 - f0) * fc)) * radiance(L), axis=1)
    return out


def gradient_sky(d):
    """A smooth environment, brighter above and toward +X: every lobe sees a gradient."""
    return smooth_colour(d) * (0.6 + 0.4 * d[..., 1:2])


CASES = {
    "dielectric": dict(inputs={"diffuseColor": "(0.6, 0.3, 0.1)", "roughness": 0.35},
                       mc=dict(albedo=(0.6, 0.3, 0.1), roughness=0.35)),
    # the split sum's own error (its lobe about r = n = v): 2.2 % of the peak on average, 4.9 %
    # at the 95th percentile here (a numpy split sum agrees with the render: 0.2 % mean, 2 % max)
    "rough_metal": dict(inputs={"diffuseColor": "(0.9, 0.7, 0.3)", "metallic": 1, "roughness": 0.6},
                        mc=dict(albedo=(0.9, 0.7, 0.3), roughness=0.6, metallic=1.0),
                        tolerance=(0.03, 0.06)),
    "glossy_metal": dict(inputs={"diffuseColor": "(0.95, 0.95, 0.95)", "metallic": 1, "roughness": 0.2},
                         mc=dict(albedo=(0.95, 0.95, 0.95), roughness=0.2, metallic=1.0)),
    "specular_workflow": dict(
        inputs={"diffuseColor": "(0.1, 0.4, 0.2)", "useSpecularWorkflow": 1,
                "specularColor": "(0.3, 0.2, 0.1)", "roughness": 0.5},
        mc=dict(albedo=(0.1, 0.4, 0.2), roughness=0.5, specular=(0.3, 0.2, 0.1))),
    "clearcoat": dict(inputs={"diffuseColor": "(0.2, 0.2, 0.7)", "roughness": 0.7, "clearcoat": 1,
                              "clearcoatRoughness": 0.3},
                      mc=dict(albedo=(0.2, 0.2, 0.7), roughness=0.7, coat=1.0, coat_roughness=0.3)),
}


@pytest.mark.parametrize("case", list(CASES))
def test_split_sum_against_monte_carlo(render_to, stage_dir, case):
    write_env(stage_dir, "sky.exr", guide_latlong(256, 128, gradient_sky))
    out, _ = render_to(sphere_stage(stage_dir, dome("sky.exr"), **CASES[case]["inputs"]),
                       pipeline="deferred_basic", resolution=f"{SIZE}x{SIZE}")
    got, _ = lighting(out)
    inside, _, N, V = sphere_pixels(margin=2)
    keep = inside & (np.sum(N * V, -1) > 0.3)  # the split sum's n = v = r breaks down at grazing
    expected = monte_carlo(N[keep], V[keep], gradient_sky, **CASES[case]["mc"])
    err = np.abs(got[keep] - expected) / expected.max()
    mean, p95 = CASES[case].get("tolerance", (0.01, 0.025))
    assert err.mean() < mean and np.percentile(err, 95) < p95, (err.mean(), np.percentile(err, 95))


@pytest.mark.parametrize("case", ["dielectric", "glossy_metal", "clearcoat"])
def test_untextured_dome_is_a_uniform_sky_diffuse_and_specular(render_to, stage_dir, case):
    """Without a texture the dome is a constant environment through the same IBL: the split
    sum is exact for a constant, so the render meets Monte Carlo closely, metals included."""
    colour = np.array([0.5, 0.25, 0.125]) * 2
    out, manifest = render_to(sphere_stage(stage_dir, dome(extra="float inputs:intensity = 2\n    "
                                                              "color3f inputs:color = (0.5, 0.25, 0.125)"),
                                           **CASES[case]["inputs"]),
                              pipeline="deferred_basic", resolution=f"{SIZE}x{SIZE}")
    assert not any("no lights" in w or "Dome" in w for w in manifest["warnings"])
    got, _ = lighting(out)
    inside, _, N, V = sphere_pixels(margin=2)
    expected = monte_carlo(N[inside], V[inside], lambda d: np.broadcast_to(colour, d.shape),
                           **CASES[case]["mc"])
    err = np.abs(got[inside] - expected) / expected.max()
    assert err.mean() < 3e-3 and err.max() < 0.02, (err.mean(), err.max())


# -- orientation ---------------------------------------------------------------------------------

def blob(d, towards, width=0.15):
    """A dim sky with one bright spot around ``towards``."""
    towards = np.asarray(towards, float) / np.linalg.norm(towards)
    angle = np.arccos(np.clip(d @ towards, -1, 1))
    return np.repeat((0.05 + 20.0 * np.exp(-(angle / width) ** 2))[..., None], 3, -1)


def _peak_normal(image, mask, N, area=1.0):
    """Brightness-weighted mean direction of the brightest pixels (sub-pixel); ``area``: the
    solid angle each pixel stands for, so the mean is not pulled toward the densest pixels."""
    lum = image.mean(-1)
    w = np.where(mask, np.maximum(lum - 0.9 * lum[mask].max(), 0.0), 0.0) * area
    n = np.sum(N * w[..., None], axis=(0, 1))
    return n / np.linalg.norm(n)


def _angle(a, b):
    return math.degrees(math.acos(np.clip(np.dot(a, b), -1, 1)))


@pytest.mark.parametrize("shading", ["diffuse", "mirror"])
def test_a_dome_turned_90_degrees_moves_its_bright_spot_90_degrees(render_to, stage_dir, shading):
    spot = np.array([-1.0, 0.0, 1.0]) / math.sqrt(2)  # in the texture's own frame
    write_env(stage_dir, "spot.exr", guide_latlong(256, 128, lambda d: blob(d, spot)))
    inputs = {"diffuseColor": "(0.8, 0.8, 0.8)"} if shading == "diffuse" else \
        {"diffuseColor": "(0.9, 0.9, 0.9)", "metallic": 1, "roughness": 0.1}
    overrides = LAMBERT if shading == "diffuse" else []
    size = 64
    peaks = []
    for turn in ("", 'float xformOp:rotateY = 90\n    uniform token[] xformOpOrder = ["xformOp:rotateY"]'):
        out, _ = render_to(sphere_stage(stage_dir, dome("spot.exr", turn), **inputs),
                           pipeline="deferred_basic", resolution=f"{size}x{size}", overrides=overrides)
        got, _ = lighting(out)
        inside, _, N, V = sphere_pixels(size)
        if shading == "mirror":  # the spot is seen where the reflected view ray meets it
            peaks.append(_peak_normal(got, inside, 2 * np.sum(N * V, -1, keepdims=True) * N - V))
        else:  # a pixel covers 1 / n.z of the sphere's normals
            peaks.append(_peak_normal(got, inside, N, 1.0 / np.maximum(N[..., 2], 0.05)))
    assert _angle(peaks[0], spot) < 4.0
    # +90 degrees about Y takes (-1, 0, 1) to (1, 0, 1), both facing the camera
    assert _angle(peaks[1], [1 / math.sqrt(2), 0.0, 1 / math.sqrt(2)]) < 4.0
    # the two views are mirror images in x, so the peak estimate's own bias toward the camera
    # (2.6 degrees for the exact irradiance of this spot, in numpy) cancels here
    assert _angle(peaks[1], peaks[0] * [-1.0, 1.0, 1.0]) < 1.0


def _looking(rotate_y, rotate_x=0.0):
    return f'''
def Camera "Cam" {{
    float focalLength = 50
    float horizontalAperture = 24
    float verticalAperture = 24
    double3 xformOp:translate = (0, 0, 0)
    float xformOp:rotateY = {rotate_y}
    float xformOp:rotateX = {rotate_x}
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateY", "xformOp:rotateX"]
}}
'''


def _background(render_to, stage_dir, env, camera, **kwargs):
    write_env(stage_dir, "env.exr", env)
    # something to render, far below the camera and out of its view
    body = camera + '''
def Cube "Far" {
    double3 xformOp:translate = (0, -500, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
''' + dome("env.exr")
    out, _ = render_to(write_stage(stage_dir, body), pipeline=kwargs.pop("pipeline", "deferred_basic"),
                       resolution="32x32", **kwargs)
    return out


def test_background_shows_the_dome_the_right_way_round(render_to, stage_dir):
    red_east = guide_latlong(64, 32, lambda d: np.where(d[..., :1] > 0, [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]))
    east = channels_by_name(_background(render_to, stage_dir, red_east, _looking(-90)) / "lighting.exr", RGB)
    west = channels_by_name(_background(render_to, stage_dir, red_east, _looking(90)) / "lighting.exr", RGB)
    assert east[..., 0].min() > 0.99 and east[..., 2].max() < 0.01  # looking toward +X: red
    assert west[..., 2].min() > 0.99 and west[..., 0].max() < 0.01
    # every pixel against the environment along its ray, from an oblique camera
    out = _background(render_to, stage_dir, guide_latlong(256, 128, smooth_colour), _looking(150, 25))
    got, alpha = lighting(out)
    _, dirs = camera_rays(32, 32, 50, 24, 24, (0, 0, 0))
    ry, rx = math.radians(150), math.radians(25)
    rot_x = np.array([[1, 0, 0], [0, math.cos(rx), -math.sin(rx)], [0, math.sin(rx), math.cos(rx)]])
    rot_y = np.array([[math.cos(ry), 0, math.sin(ry)], [0, 1, 0], [-math.sin(ry), 0, math.cos(ry)]])
    world = dirs @ (rot_y @ rot_x).T  # USD applies rotateX first, then rotateY
    np.testing.assert_allclose(got, smooth_colour(world), rtol=0.01)
    assert alpha.max() == 0.0


def test_background_off_and_in_the_forward_pass(render_to, stage_dir):
    env = guide_latlong(64, 32, smooth_colour)
    off = _background(render_to, stage_dir, env, _looking(30), overrides=["lighting.dome_background=false"])
    assert channels_by_name(off / "lighting.exr", RGB).max() == 0.0
    deferred = _background(render_to, stage_dir, env, _looking(30))
    forward = _background(render_to, stage_dir, env, _looking(30), pipeline="forward")
    a = channels_by_name(deferred / "beauty.exr", ("R", "G", "B", "A"))
    b = channels_by_name(forward / "beauty.exr", ("R", "G", "B", "A"))
    assert a[..., :3].min() > 0.1 and np.abs(a - b).max() < 1e-3 * a.max()
    fwd_off = _background(render_to, stage_dir, env, _looking(30), pipeline="forward",
                          overrides=["forward.dome_background=false"])
    assert channels_by_name(fwd_off / "lighting.exr", RGB).max() == 0.0


# -- several domes, AO, frames -------------------------------------------------------------------

def test_several_domes_add_up(render_to, stage_dir):
    spin = 'float xformOp:rotateY = 90\n    uniform token[] xformOpOrder = ["xformOp:rotateY"]'
    half = lambda d: np.repeat((d[..., 1:2] > 0).astype(float), 3, -1)  # noqa: E731
    write_env(stage_dir, "smooth.exr", guide_latlong(256, 128, smooth_colour))
    write_env(stage_dir, "half.exr", guide_latlong(256, 128, half))
    inputs = {"diffuseColor": "(0.7, 0.7, 0.7)", "metallic": 1, "roughness": 0.3}
    two = dome("smooth.exr", spin, "A") + dome("half.exr", "float inputs:intensity = 0.5", "B") + \
        dome(None, "color3f inputs:color = (0.2, 0.1, 0)", "C")
    out_two, _ = render_to(sphere_stage(stage_dir, two, **inputs), pipeline="deferred_basic",
                           resolution=f"{SIZE}x{SIZE}")
    # one dome holding the sum, made here: +90 about Y shows f(R^T d)
    c, s = 0.0, 1.0
    rot = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    write_env(stage_dir, "sum.exr", guide_latlong(256, 128, lambda d: smooth_colour(d @ rot) + 0.5 * half(d)
                                                  + np.array([0.2, 0.1, 0.0])))
    out_one, _ = render_to(sphere_stage(stage_dir, dome("sum.exr"), **inputs), pipeline="deferred_basic",
                           resolution=f"{SIZE}x{SIZE}")
    a, b = channels_by_name(out_two / "lighting.exr", RGB), channels_by_name(out_one / "lighting.exr", RGB)
    assert np.abs(a - b).mean() < 2e-3 * b.max() and np.abs(a - b).max() < 0.03 * b.max()


CONTACT = '''
def Mesh "Floor" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-3, -1, 3), (3, -1, 3), (3, -1, -3), (-3, -1, -3)]
    rel material:binding = </Looks/M>
}
'''
AO_PIPELINE = '''version: 1
resolution: [64, 64]
passes:
  - gbuffer: {}
  - ssao: {half_resolution: false, radius: 0.8}
  - lighting: {occlusion: %s, shading_model: %s}
  - tonemap: {}
  - display: {}
aovs: [lighting, ssao, normal, position]
'''


@pytest.mark.parametrize("model", ["blinn_phong", "preview_surface"])
def test_ao_scales_the_dome_diffuse_and_occludes_its_specular(render_to, stage_dir, model):
    camera = square_camera("(0, 1.5, 7)", -12)
    inputs = {"diffuseColor": "(0.8, 0.8, 0.8)"} if model == "blinn_phong" else \
        {"diffuseColor": "(0.9, 0.9, 0.9)", "metallic": 1, "roughness": 0.4}
    stage = sphere_stage(stage_dir, CONTACT + dome(), camera=camera, **inputs)
    runs = []
    for occlusion in ("ssao", "null"):
        pipeline = stage_dir / f"ao_{occlusion}.yaml"
        pipeline.write_text(AO_PIPELINE % (occlusion, model))
        out, _ = render_to(stage, pipeline=str(pipeline), overrides=["lighting.specular_strength=0"]
                           if model == "blinn_phong" else [])
        runs.append(out)
    lit_ao, lit = (channels_by_name(o / "lighting.exr", RGB) for o in runs)
    ao = channels_by_name(runs[0] / "ssao.exr", ("ao",))[..., 0]
    covered = channels_by_name(runs[1] / "lighting.exr", ("A",))[..., 0] > 0
    occluded = covered & (ao < 0.9)
    assert occluded.sum() > 20  # the sphere's contact shadow on the floor
    if model == "blinn_phong":  # diffuse only: the dome times the AO
        np.testing.assert_allclose(lit_ao[covered], lit[covered] * ao[covered, None], rtol=3e-3, atol=1e-4)
        return
    # a metal has only the specular: times Lagarde's occlusion of (n.v, ao, alpha = 0.16)
    N = channels_by_name(runs[1] / "normal.exr", ("N.x", "N.y", "N.z"))
    P = channels_by_name(runs[1] / "position.exr", ("P.x", "P.y", "P.z"))
    V = np.array([0.0, 1.5, 7.0]) - P
    nv = np.maximum(np.sum(N * V, -1) / np.linalg.norm(V, axis=-1), 0.0)
    so = np.clip((nv + ao) ** (2.0 ** (-16 * 0.16 - 1)) - 1 + ao, 0, 1)
    np.testing.assert_allclose(lit_ao[occluded], lit[occluded] * so[occluded, None], rtol=0.01, atol=1e-3)
    assert (lit_ao[occluded].mean(-1) < 0.98 * lit[occluded].mean(-1)).mean() > 0.9


def test_prefiltering_runs_once_per_render(render_to, stage_dir):
    write_env(stage_dir, "spot.exr", guide_latlong(128, 64, lambda d: blob(d, [1, 0, 1], 0.3)))
    turning = '''float xformOp:rotateY.timeSamples = { 1: 0, 2: 45, 3: 90 }
    float inputs:intensity.timeSamples = { 1: 1, 3: 2 }
    uniform token[] xformOpOrder = ["xformOp:rotateY"]'''
    stage = sphere_stage(stage_dir, dome("spot.exr", turning), diffuseColor="(0.8, 0.8, 0.8)",
                         metallic=1, roughness=0.3)
    out, manifest = render_to(stage, pipeline="deferred_basic", resolution="32x32", frames="1:3")
    assert all("dome" not in f["uploaded"] for f in manifest["frames"][1:])
    assert manifest["stats"]["dome"]["textures"][0]["file"].endswith("spot.exr")
    frames = [channels_by_name(out / f"lighting.000{i}.exr", RGB) for i in (1, 2, 3)]
    assert np.abs(frames[0] - frames[2]).max() > 0.1  # it did turn and brighten
    # the last frame, made from uniforms only, equals a render of that frame alone
    still, _ = render_to(stage, pipeline="deferred_basic", resolution="32x32", time=3)
    np.testing.assert_allclose(frames[2], channels_by_name(still / "lighting.exr", RGB), atol=2e-3)


def test_the_prefilter_is_compiled_once_in_the_sessions_program_cache(stage_dir):
    """The domes' compute program comes from the session's ProgramCache (so `usdrender warmup`
    caches it), and a new texture rebuilds the maps in the dome pass without compiling it
    again."""
    from usdrender.passes.base import REGISTRY
    from usdrender.pipeline import Pipeline
    from usdrender.scene import resolve_time
    from usdrender.scene.camera import camera_data
    from usdrender.session import RenderSession

    write_env(stage_dir, "a.exr", guide_latlong(64, 32, gradient_sky))
    write_env(stage_dir, "b.exr", guide_latlong(64, 32, lambda d: blob(d, [1, 0, 0], 0.3)))
    pipeline = Pipeline.build([REGISTRY["gbuffer"].example(), REGISTRY["lighting"].example()],
                              ["lighting"], resolution=(16, 16))
    compiled = []
    with RenderSession() as session:
        for name in ("a", "b"):
            stage = sphere_stage(stage_dir, dome(f"{name}.exr"), name=f"{name}.usda")
            usd = session.open_stage(str(stage))
            scene = session.extract(resolve_time(usd, None))
            session.upload(scene)
            graph = session.graph(pipeline, (16, 16), aovs=["lighting"])
            graph.camera = camera_data(scene, 16, 16)
            timings = graph.execute()
            maps = graph.resource("dome.maps")
            assert "dome" in timings and graph.contexts["dome"].changed  # rebuilt for the texture
            assert maps.programs is session.programs
            assert graph.stats["dome"]["textures"][0]["file"].endswith(f"{name}.exr")
            session.release_graph(graph)
            compiled.append(session.programs.compiled)
        assert compiled[1] == compiled[0]  # b's maps reuse the prefilter compiled for a's


# -- the other passes and modes ------------------------------------------------------------------

GLASS = '''
def Sphere "Glass" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    double radius = 0.5
    double3 xformOp:translate = (0.6, 0.3, 2)
    uniform token[] xformOpOrder = ["xformOp:translate"]
    rel material:binding = </Looks/Glass>
}
def Scope "Looks2" {}
'''
HYBRID = '''version: 1
resolution: [64, 64]
passes:
  - gbuffer: {}
  - lighting: {mode: %s}
  - transparent: {source: lighting}
  - tonemap: {source: hdr.transparent}
  - display: {}
aovs: [transparent]
'''


def _dome_scene(stage_dir):
    write_env(stage_dir, "sky.exr", guide_latlong(128, 64, gradient_sky))
    looks = 'def Scope "Looks" {' + preview_material("M", diffuseColor="(0.9, 0.6, 0.3)", metallic=1,
                                                     roughness=0.25) + \
        preview_material("Glass", diffuseColor="(0.2, 0.5, 0.9)", opacity=0.4, roughness=0.1) + "}\n"
    body = CAMERA + looks + '''
def Sphere "Ball" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    double radius = 1
    rel material:binding = </Looks/M>
}
def SphereLight "Bulb" {
    float inputs:radius = 0.1
    float inputs:intensity = 30
    double3 xformOp:translate = (1.5, 1, 2)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
''' + GLASS.replace('def Scope "Looks2" {}\n', "") + dome("sky.exr")
    return write_stage(stage_dir, body)


def test_forward_and_transparent_get_the_same_dome_as_deferred(render_to, stage_dir):
    stage = _dome_scene(stage_dir)
    pipeline = stage_dir / "hybrid.yaml"
    pipeline.write_text(HYBRID % "fullscreen")
    deferred, _ = render_to(stage, pipeline=str(pipeline))
    forward, _ = render_to(stage, pipeline="forward", resolution="64x64")
    a = channels_by_name(deferred / "beauty.exr", ("R", "G", "B", "A"))
    b = channels_by_name(forward / "beauty.exr", ("R", "G", "B", "A"))
    assert 0.0 < a[..., 3].mean() < 1.0 and a[..., :3].min() > 0.0  # background and glass seen
    assert np.abs(a - b).max() < 1e-3 * a[..., :3].max()


@pytest.mark.parametrize("mode", ["volumes", "tiled", "clustered"])
def test_lighting_modes_equal_fullscreen_with_a_dome(render_to, stage_dir, mode):
    stage = _dome_scene(stage_dir)
    images = []
    for m in ("fullscreen", mode):
        pipeline = stage_dir / f"{m}.yaml"
        pipeline.write_text(HYBRID % m)
        out, _ = render_to(stage, pipeline=str(pipeline))
        images.append(channels_by_name(out / "transparent.exr", ("R", "G", "B", "A")))
    assert np.abs(images[0] - images[1]).max() < 1e-3 * images[0][..., :3].max()


# -- bad input and info ---------------------------------------------------------------------------

def test_missing_texture_warns_falls_back_to_the_colour_and_fails_strict(render_to, stage_dir):
    from typer.testing import CliRunner

    from usdrender.cli import app

    colour = 'color3f inputs:color = (0.3, 0.6, 0.9)'
    stage = sphere_stage(stage_dir, dome("nowhere/sky.exr", colour))
    out, manifest = render_to(stage, pipeline="deferred_basic", resolution="24x24", overrides=LAMBERT)
    (warning,) = [w for w in manifest["warnings"] if "Sky" in w]
    assert "/Sky" in warning and "nowhere/sky.exr" in warning and "uniform sky" in warning
    plain, _ = render_to(sphere_stage(stage_dir, dome(None, colour), name="plain.usda"),
                         pipeline="deferred_basic",
                         resolution="24x24", overrides=LAMBERT)
    np.testing.assert_array_equal(channels_by_name(out / "lighting.exr", RGB),
                                  channels_by_name(plain / "lighting.exr", RGB))
    with pytest.raises(InputError, match="--strict: /Sky: DomeLight texture nowhere/sky.exr"):
        render_to(stage, resolution="24x24", strict=True)
    result = CliRunner().invoke(app, ["render", str(stage), "-o", str(stage_dir / "strict"), "--strict"])
    assert result.exit_code == 2


def test_info_lists_each_dome(stage_dir):
    from usdrender.info import stage_info

    write_env(stage_dir, "probe.exr", np.ones((40, 40, 3)))
    stage = sphere_stage(stage_dir, dome("probe.exr", name="Probe") + dome(name="Fill"))
    info = stage_info(str(stage))
    domes = {d["path"]: d for d in info["domes"]}
    assert domes["/Probe"]["texture"].endswith("probe.exr")
    assert domes["/Probe"]["format"] == "angular" and domes["/Probe"]["resolution"] == [40, 40]
    assert domes["/Fill"]["texture"] is None and domes["/Fill"]["format"] is None
    assert json.dumps(info)  # serializable for --json


SSR_PIPELINE = '''version: 1
resolution: [64, 64]
passes:
  - gbuffer: {}
  - lighting: {}
  - ssr: {half_resolution: false, edge_fade: 0.0, thickness: 5.0}
  - tonemap: {source: hdr.ssr}
  - display: {}
aovs: [lighting, ssr]
'''


def test_a_screen_space_reflection_replaces_the_domes_reflection(render_to, stage_dir):
    """A white mirror floor under a uniform dome reflects the dome (radiance 1) everywhere, and
    the sphere where SSR finds it: there the floor shows the sphere alone, not the sky too."""
    looks = 'def Scope "Looks" {' + preview_material("Mirror", diffuseColor="(1, 1, 1)", metallic=1,
                                                     roughness=0) + \
        preview_material("Red", diffuseColor="(0.8, 0.1, 0.1)", roughness=0.8) + "}\n"
    body = square_camera("(0, 2.5, 7)", -20) + looks + '''
def Mesh "Floor" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-20, 0, 20), (20, 0, 20), (20, 0, -20), (-20, 0, -20)]
    rel material:binding = </Looks/Mirror>
}
def Sphere "Ball" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    double radius = 1
    double3 xformOp:translate = (0, 1, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
    rel material:binding = </Looks/Red>
}
''' + dome()
    pipeline = stage_dir / "ssr.yaml"
    pipeline.write_text(SSR_PIPELINE)
    out, _ = render_to(write_stage(stage_dir, body), pipeline=str(pipeline))
    lit = channels_by_name(out / "lighting.exr", RGB)
    ssr = channels_by_name(out / "ssr.exr", ("R", "G", "B", "hit"))
    beauty = channels_by_name(out / "beauty.exr", RGB)
    # the floor's pixels: the lighting shows them reflecting the uniform sky, white (1, 1, 1)
    floor = np.all(np.abs(lit - 1.0) < 0.02, axis=-1)
    hits = floor & (ssr[..., 3] > 0) & interior(ssr[..., 3] > 0, 2)
    assert hits.sum() > 30 and (floor & (ssr[..., 3] == 0)).sum() > 100
    # hit: the sphere's reflection (F = 1 for a white metal), the sky behind it removed
    np.testing.assert_allclose(beauty[hits], ssr[hits][:, :3], atol=0.03)
    # no hit: the sky's reflection stays
    missed = floor & (ssr[..., 3] == 0)
    np.testing.assert_allclose(beauty[missed], lit[missed], atol=1e-3)


def test_bench_frame_reports_what_the_domes_cost(tmp_path):
    from usdrender.bench.frame import frame_benchmark

    result = frame_benchmark(None, "deferred_basic", "64x36", 1, str(tmp_path / "bench.json"))
    domes = result["domes"]
    assert domes["pass"] == "lighting" and domes["with_domes_ms"] > 0 and domes["without_domes_ms"] > 0
    assert domes["dome_ms"] == pytest.approx(domes["with_domes_ms"] - domes["without_domes_ms"])
    assert domes["environment"] == [256, 128] and domes["bake_ms"] > 0
    assert json.loads((tmp_path / "bench.json").read_text())[0]["domes"] == domes
    # and the G-buffer pass's untaken texture branches: the default scene's six materials (and
    # the fallback of its unbound prims) are constant, so its one variant is the compiled-out one
    texture_code = result["texture_code"]
    assert texture_code["variants"] == ["constant"] and texture_code["materials"] == 7
    assert min(texture_code[f"{m}_ms"] for m in ("variants", "compiled_out", "dynamic")) > 0
