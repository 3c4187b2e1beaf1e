"""Environment maps without GL: the UsdLux lat-long convention, every texture format against
re-projections written here independently of the converter, the irradiance map and SH9 against
closed forms and the cosine integral,
the split-sum table against a brute-force integral, and DomeLight prims read from USD."""

import math

import numpy as np
import pytest
from helpers.latlong import guide_latlong, smooth_colour
from helpers.stages import write_stage

from usdrender.gpu.brdf_lut import brdf_lut, compute_brdf_lut
from usdrender.scene import envmap
from usdrender.scene.texture_files import TextureFiles


def test_latlong_axes_follow_usdlux():
    np.testing.assert_allclose(envmap.latlong_direction(0.5, 0.5), [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(envmap.latlong_direction(0.25, 0.5), [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(envmap.latlong_direction(0.75, 0.5), [-1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(envmap.latlong_direction(0.3, 0.0), [0, 1, 0], atol=1e-12)
    d = envmap.latlong_directions(16, 8)
    np.testing.assert_allclose(d, guide_latlong(16, 8, lambda x: x), atol=1e-12)
    u, v = envmap.direction_to_latlong(d)
    np.testing.assert_allclose(u, np.broadcast_to((np.arange(16) + 0.5) / 16, (8, 16)), atol=1e-12)
    np.testing.assert_allclose(v, np.broadcast_to(((np.arange(8) + 0.5) / 8)[:, None], (8, 16)),
                               atol=1e-12)
    assert envmap.texel_solid_angles(64, 32).sum() * 64 == pytest.approx(4 * math.pi, rel=1e-12)


# -- independent re-projections: (format image) pixel -> direction --------------------------


def ball_image(size, fmt):
    """A mirror ball / angular map of smooth_colour: each pixel's direction from its own
    geometry (the reflection of a view along -Z off the ball, or theta linear in radius)."""
    c = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    x, y = np.meshgrid(c, -c)  # y up, first row on top
    r2 = x * x + y * y
    inside = r2 < 1.0
    if fmt == "mirroredBall":
        nz = np.sqrt(np.clip(1.0 - r2, 0.0, 1.0))
        n = np.stack([x, y, nz], axis=-1)
        view = np.array([0.0, 0.0, -1.0])
        d = view - 2.0 * (n @ view)[..., None] * n
    else:
        theta = np.sqrt(r2) * math.pi
        phi = np.arctan2(y, x)
        d = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)
    return np.where(inside[..., None], smooth_colour(d), 0.0), inside


def cross_image(face):
    """A vertical cross of smooth_colour, faces placed and oriented as envmap's docstring says
    (the cube's net seen from inside: +X, +Z, -X in the middle row, +Y above, -Y and -Z below)."""
    image = np.zeros((4 * face, 3 * face, 3))
    c = (np.arange(face) + 0.5) / face * 2.0 - 1.0
    s, t = np.meshgrid(c, c)  # s to the right, t down
    one = np.ones_like(s)
    faces = {  # (column, row): direction of pixel (s, t)
        (1, 0): (-s, one, t),      # +Y, its bottom edge meets +Z's top
        (0, 1): (one, -t, s),      # +X, left of +Z
        (1, 1): (-s, -t, one),     # +Z, right is -X
        (2, 1): (-one, -t, -s),    # -X
        (1, 2): (-s, -one, -t),    # -Y, below +Z
        (1, 3): (-s, t, -one),     # -Z, below -Y
    }
    for (col, row), (x, y, z) in faces.items():
        d = np.stack([x, y, z], axis=-1)
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        image[row * face:(row + 1) * face, col * face:(col + 1) * face] = smooth_colour(d)
    return image


@pytest.mark.parametrize("fmt", ["mirroredBall", "angular"])
def test_ball_formats_convert_to_the_same_latlong(fmt):
    image, _ = ball_image(256, fmt)
    latlong = envmap.to_latlong(image, fmt)
    assert latlong.shape == (256, 512, 3)
    expected = guide_latlong(512, 256, smooth_colour)
    d = guide_latlong(512, 256, lambda x: x)
    # the ball's rim (directions near -Z) is squeezed into a ring of pixels; leave it out
    keep = d[..., 2] > (-0.5 if fmt == "mirroredBall" else -0.9)
    err = np.abs(latlong - expected)[keep]
    assert err.max() < 0.03 and err.mean() < 3e-3


def test_vertical_cross_converts_to_the_same_latlong():
    latlong = envmap.to_latlong(cross_image(64), "cubeMapVerticalCross")
    assert latlong.shape == (128, 256, 3)
    err = np.abs(latlong - guide_latlong(256, 128, smooth_colour))
    assert err.max() < 0.03 and err.mean() < 2e-3


def test_a_flipped_cross_is_caught():
    """The round trip fails when a face is mirrored: the check above can fail."""
    image = cross_image(32)
    image[32:64, 32:64] = image[32:64, 32:64][:, ::-1]  # +Z mirrored left-right
    err = np.abs(envmap.to_latlong(image, "cubeMapVerticalCross") - guide_latlong(128, 64, smooth_colour))
    assert err.max() > 0.3


def test_rotated_latlong_matches_the_rotated_function():
    angle = math.radians(90)
    rot = np.array([[math.cos(angle), 0, math.sin(angle)], [0, 1, 0],
                    [-math.sin(angle), 0, math.cos(angle)]])  # about +Y
    image = guide_latlong(256, 128, smooth_colour)
    rotated = envmap.rotate_latlong(image, rot)
    # the rotated environment seen along d is the original along rot^T d
    expected = guide_latlong(256, 128, lambda d: smooth_colour(d @ rot))
    assert np.abs(rotated - expected).max() < 0.01


@pytest.mark.parametrize("size, fmt", [((512, 256), "latlong"), ((300, 400), "cubeMapVerticalCross"),
                                       ((200, 200), "angular"), ((300, 100), None)])
def test_automatic_format_by_aspect(size, fmt):
    assert envmap.automatic_format(*size) == fmt


# -- the irradiance map ------------------------------------------------------------------------


def _horizon_sky(d):
    """A hard horizon, a bright band above it and a low sun off to one side (nothing symmetric
    in longitude), as scenes/sky.exr has."""
    sky = np.where(d[..., 1:2] > 0, [0.3, 0.45, 0.9], [0.2, 0.18, 0.16])
    band = (d[..., 1:2] > 0) & (d[..., 1:2] < 0.15)
    sun = 40.0 * (d @ np.array([0.6, 0.3, -0.74]) / np.linalg.norm([0.6, 0.3, -0.74]) > 0.99)
    return sky + 1.5 * band + sun[..., None]


def _cosine_integral(image, n):
    """E(n) = sum over the texels of L max(n.l, 0) times the texel's exact solid angle."""
    h, w = image.shape[:2]
    d = guide_latlong(w, h, lambda x: x).reshape(-1, 3)
    omega = np.broadcast_to(envmap.texel_solid_angles(w, h), (h, w)).reshape(-1, 1)
    return np.maximum(n @ d.T, 0.0) @ (image.reshape(-1, image.shape[-1]) * omega)


def test_irradiance_map_of_a_hard_horizon_is_the_cosine_integral_where_sh9_rings():
    image = guide_latlong(128, 64, _horizon_sky)
    rng = np.random.default_rng(3)
    n = np.concatenate([rng.normal(size=(100, 3)), [[0, 1, 0], [0, -1, 0], [0, 0.05, 1]]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    exact = _cosine_integral(image, n)
    got = envmap.sample_irradiance(envmap.irradiance_latlong(image), n)
    np.testing.assert_allclose(got, exact, rtol=2e-3, atol=1e-3 * exact.max())
    sh9 = envmap.sh9_irradiance(envmap.sh9_project(image), n)
    assert np.abs(sh9 / exact - 1.0).max() > 0.03  # what the map replaces in the shading


def test_irradiance_map_of_a_half_white_dome_is_the_closed_form_to_the_poles():
    half = guide_latlong(64, 32, lambda d: np.repeat((d[..., 1:2] > 0).astype(float), 3, -1))
    E = envmap.irradiance_latlong(half)
    assert E.shape == (65, 128, 3)
    # row i is latitude pi / 2 - pi i / 64, the poles included: E = pi (1 + sin(latitude)) / 2
    latitude = np.pi / 2 - np.pi * np.arange(65) / 64
    np.testing.assert_allclose(E[..., 0], np.broadcast_to((np.pi * (1 + np.sin(latitude)) / 2)[:, None],
                                                         (65, 128)), atol=2e-3 * np.pi)
    np.testing.assert_allclose(E[0], np.pi, rtol=1e-3)  # straight up: the whole white half


def test_reduced_latlong_keeps_the_radiant_power():
    image = guide_latlong(256, 128, _horizon_sky)
    power = (image * envmap.texel_solid_angles(256, 128)[..., None]).sum(axis=(0, 1))
    for width in (64, 512):
        small = envmap.reduce_latlong(image, width)
        assert small.shape == (width // 2, width, 3)
        got = (small * envmap.texel_solid_angles(width, width // 2)[..., None]).sum(axis=(0, 1))
        np.testing.assert_allclose(got, power, rtol=1e-5)


# -- SH9 ------------------------------------------------------------------------------------------


def test_sh9_irradiance_of_a_half_white_dome_is_the_closed_form():
    half = guide_latlong(256, 128, lambda d: np.repeat((d[..., 1:2] > 0).astype(float), 3, -1))
    sh = envmap.sh9_project(half)
    n = envmap.latlong_directions(32, 16)
    E = envmap.sh9_irradiance(sh, n)[..., 0]
    # a uniform upper hemisphere of radiance 1: E = pi (1 + n_y) / 2
    np.testing.assert_allclose(E, math.pi * (1 + n[..., 1]) / 2, atol=2e-3 * math.pi)


def test_sh9_irradiance_of_a_constant_dome_is_pi():
    sh = envmap.sh9_project(np.full((64, 128, 3), 0.7))
    E = envmap.sh9_irradiance(sh, envmap.latlong_directions(8, 4))
    # the texel-centre quadrature leaves O(1 / H^2) in the higher bands
    np.testing.assert_allclose(E, 0.7 * math.pi, rtol=5e-4)


def test_sh9_rotation_equals_projecting_the_rotated_map():
    rng = np.random.default_rng(1)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    image = guide_latlong(256, 128, smooth_colour)
    direct = envmap.sh9_project(guide_latlong(256, 128, lambda d: smooth_colour(d @ q)))
    np.testing.assert_allclose(envmap.sh9_rotation(q) @ envmap.sh9_project(image), direct, atol=1e-3)


# -- the split-sum table ----------------------------------------------------------------------------


def brute_force_albedo(n_dot_v, roughness, f0, f90, n=400):
    """Directional albedo of the specification's lobe (normalized GGX, no epsilon) by a
    midpoint rule over the hemisphere of light directions: no importance sampling, no half
    vectors sampled."""
    theta = (np.arange(n) + 0.5) / n * (math.pi / 2)
    phi = (np.arange(2 * n) + 0.5) / (2 * n) * 2 * math.pi
    t, p = np.meshgrid(theta, phi, indexing="ij")
    light = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1)
    view = np.array([math.sqrt(1 - n_dot_v**2), 0.0, n_dot_v])
    h = light + view
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    nl, nh, vh = light[..., 2], h[..., 2], h @ view
    a2 = roughness**4
    D = a2 / (math.pi * (nh * nh * (a2 - 1) + 1) ** 2)
    k = roughness**2 / 2
    G = (n_dot_v / (n_dot_v * (1 - k) + k)) * (nl / (nl * (1 - k) + k))
    F = f0 + (f90 - f0) * (1 - vh) ** 5
    f = F * G * D / (4 * nl * n_dot_v)  # nl > 0 at every midpoint
    d_omega = np.sin(t) * (math.pi / 2 / n) * (2 * math.pi / (2 * n))
    return float(np.sum(f * nl * d_omega))


def test_the_shipped_brdf_table_is_the_integral_of_brdf_lut_py():
    """usdrender/data/brdf_lut.npz is what `python -m usdrender.gpu.brdf_lut` writes: a change
    to the integration without writing the table again fails here."""
    np.testing.assert_allclose(brdf_lut(), compute_brdf_lut(), rtol=0, atol=1e-6)


@pytest.mark.parametrize("n_dot_v, roughness", [(0.9, 0.3), (0.5, 0.5), (0.25, 0.8), (0.7, 1.0)])
def test_brdf_table_against_a_brute_force_integral(n_dot_v, roughness):
    lut = brdf_lut()
    size = lut.shape[0]
    # the texel centres nearest the point, so the table's own values are compared
    i, j = (min(size - 1, round(x * size - 0.5)) for x in (n_dot_v, roughness))
    nv, r = (i + 0.5) / size, (j + 0.5) / size
    a, b = lut[j, i, :2]
    for f0, f90 in ((0.04, 1.0), (1.0, 1.0), (0.5, 0.8)):
        assert f0 * a + f90 * b == pytest.approx(brute_force_albedo(nv, r, f0, f90), abs=4e-3)


# -- DomeLight prims ----------------------------------------------------------------------------


def _write_exr(path, pixels):
    from usdrender.output.images import write_exr

    write_exr(path, np.asarray(pixels, np.float32), ("R", "G", "B"), "float")


def _domes(tmp_path, body, up_axis="Y"):
    from usdrender.scene import extract_scene, open_stage, resolve_time

    stage_path = write_stage(tmp_path, 'def Cube "Box" {}\n' + body, up_axis=up_axis)
    stage = open_stage(str(stage_path))
    return extract_scene(stage, resolve_time(stage, None), texture_files=TextureFiles()).domes


def test_dome_emission_orientation_and_texture(tmp_path):
    _write_exr(tmp_path / "env.exr", np.ones((8, 16, 3)))
    (dome,) = _domes(tmp_path, '''
def DomeLight "Sky" {
    asset inputs:texture:file = @env.exr@
    float inputs:intensity = 2
    float inputs:exposure = 1
    color3f inputs:color = (0.5, 1, 0.25)
    float inputs:diffuse = 0.5
    float xformOp:rotateY = 90
    double3 xformOp:scale = (3, 3, 3)
    uniform token[] xformOpOrder = ["xformOp:rotateY", "xformOp:scale"]
}
''')
    assert dome.radiance == pytest.approx((2.0, 4.0, 1.0))
    assert dome.diffuse == 0.5 and dome.specular == 1.0
    assert dome.format == "latlong" and dome.resolution == (16, 8)
    # +90 about Y takes the dome's longitude 0 (+Z) to +X, scale removed
    np.testing.assert_allclose(dome.rotation @ [0, 0, 1], [1, 0, 0], atol=1e-9)
    np.testing.assert_allclose(dome.rotation @ dome.rotation.T, np.eye(3), atol=1e-9)


@pytest.mark.parametrize("schema, pole, up_axis, top", [
    ("DomeLight", None, "Z", (0, 1, 0)),      # DomeLight: +Y whatever the stage says
    ("DomeLight_1", None, "Z", (0, 0, 1)),    # poleAxis "scene" on a Z-up stage
    ("DomeLight_1", "Y", "Z", (0, 1, 0)),
    ("DomeLight_1", "Z", "Y", (0, 0, 1)),
    ("DomeLight_1", None, "Y", (0, 1, 0)),
])
def test_pole_axis(tmp_path, schema, pole, up_axis, top):
    attr = f'uniform token poleAxis = "{pole}"' if pole else ""
    (dome,) = _domes(tmp_path, f'def {schema} "Sky" {{\n    {attr}\n}}\n', up_axis)
    np.testing.assert_allclose(dome.rotation @ [0, 1, 0], top, atol=1e-12)
    if top == (0, 0, 1):  # UsdLux: longitude 0 then looks along -Y
        np.testing.assert_allclose(dome.rotation @ [0, 0, 1], [0, -1, 0], atol=1e-12)


@pytest.mark.parametrize("file, make, reason", [
    ("missing.exr", None, "no such file"),
    ("garbage.exr", lambda p: p.write_bytes(b"not an image"), "cannot read it"),
    ("square.exr", lambda p: _write_exr(p, np.ones((8, 16, 3))), "a vertical cross is 3 faces"),
])
def test_bad_dome_texture_warns_and_falls_back(tmp_path, file, make, reason):
    from usdrender import log

    if make:
        make(tmp_path / file)
    fmt = "cubeMapVerticalCross" if file == "square.exr" else "automatic"
    log.take_warnings()
    (dome,) = _domes(tmp_path, f'''
def DomeLight "Sky" {{
    asset inputs:texture:file = @{file}@
    token inputs:texture:format = "{fmt}"
}}
''')
    assert dome.image is None and dome.texture is None and dome.emits
    bad = log.bad_input_warnings()
    log.take_warnings()
    assert len(bad) == 1 and "/Sky" in bad[0] and file in bad[0] and reason in bad[0]


def test_radiance_hdr_texture_reads_as_scene_linear(tmp_path):
    import OpenImageIO as oiio

    pixels = guide_latlong(32, 16, smooth_colour).astype(np.float32) * 3.0
    out = oiio.ImageOutput.create(str(tmp_path / "sky.hdr"))
    assert out.open(str(tmp_path / "sky.hdr"), oiio.ImageSpec(32, 16, 3, "float"))
    out.write_image(pixels)
    out.close()
    (dome,) = _domes(tmp_path, 'def DomeLight "Sky" {\n    asset inputs:texture:file = @sky.hdr@\n}\n')
    assert dome.format == "latlong" and dome.resolution == (32, 16)
    rgb = envmap.radiance_rgb(dome.image.pixels, dome.image.eight_bit)
    # RGBE: 8-bit mantissas sharing the brightest channel's exponent
    assert (np.abs(rgb - pixels) <= pixels.max(-1, keepdims=True) / 128).all()


def test_eight_bit_dome_textures_are_decoded_from_srgb():
    texel = np.array([[[188, 128, 0]]], dtype=np.uint8)
    np.testing.assert_allclose(envmap.radiance_rgb(texel, True)[0, 0],
                               [0.5029, 0.2158, 0.0], atol=1e-3)
    grey = envmap.radiance_rgb(np.array([[[np.nan], [-1.0], [2.0]]], np.float32), False)
    np.testing.assert_array_equal(grey[0], [[0, 0, 0], [0, 0, 0], [2, 2, 2]])
