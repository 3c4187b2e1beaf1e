"""Area lights, UsdLux units, ShapingAPI and IES (docs/lights.md) against closed forms and
independent numpy references: the rectangle's and the disk's form factors, a sphere's exact
irradiance (above and partly below the horizon), the LTC specular against Monte Carlo
integration of Storm's BRDF, cone / focus / IES shaping against their definitions."""

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from helpers.reference import ggx_lobe
from helpers.stages import floor_stage, light_prim, preview_material, square_camera, write_stage

from usdrender.output.images import channels_by_name, write_exr

pytestmark = pytest.mark.gl

SIZE = "96x96"
# irradiance times albedo 0.5, no range window to speak of, every pixel's own loop (the
# oracles' tolerances are under the half-rate estimate's bound, docs/lights.md "Shading rate")
DIFFUSE = ["lighting.shading_model=blinn_phong", "lighting.specular_strength=0",
           "lighting.cutoff=1e-6", "lighting.shading_rate=full"]


def _light(kind: str, name: str, attrs: str, translate=(0.0, 1.5, 0.0), rotate_x=-90.0,
           schemas: str = "") -> str:
    """A light above the floor, facing down by default (its -Z turned by ``rotate_x``)."""
    return light_prim(kind, name, attrs, translate, (rotate_x, 0.0, 0.0), schemas)


def _floor_irradiance(render_to, stage, overrides=()):
    out, manifest = render_to(stage, pipeline="deferred_basic", resolution=SIZE,
                              overrides=[*DIFFUSE, *overrides])
    P = channels_by_name(out / "position.exr", ("P.x", "P.y", "P.z"))
    rgb = channels_by_name(out / "lighting.exr", ("R", "G", "B"))
    return P, rgb / 0.5, manifest  # the floor's albedo is 0.5


def _corner(a, b, c):
    """Form factor of a rectangle a x b parallel to the receiver, one corner above it (GUIDE 8),
    odd in a and b so that signed corners add up."""
    X, Y = a / c, b / c
    sx, sy = np.sqrt(1 + X * X), np.sqrt(1 + Y * Y)
    return (X / sx * np.arctan(Y / sx) + Y / sy * np.arctan(X / sy)) / (2 * np.pi)


@pytest.mark.parametrize("normalize", [False, True])
def test_rect_light_irradiance_matches_the_form_factor(render_to, stage_dir, normalize):
    w, h, L, centre = 1.2, 0.8, 10.0, np.array([0.3, 1.5, -0.2])
    attrs = (f"    float inputs:width = {w}\n    float inputs:height = {h}\n"
             f"    float inputs:intensity = {L}\n    bool inputs:normalize = {int(normalize)}")
    stage = floor_stage(stage_dir, _light("RectLight", "Panel", attrs, tuple(centre)))
    P, E, _ = _floor_irradiance(render_to, stage)
    # rotateX(-90): local X is world X, local Y world -Z, the light faces down
    x0, x1 = centre[0] - w / 2 - P[..., 0], centre[0] + w / 2 - P[..., 0]
    z0, z1 = centre[2] - h / 2 - P[..., 2], centre[2] + h / 2 - P[..., 2]
    c = centre[1] - P[..., 1]
    F = _corner(x1, z1, c) - _corner(x0, z1, c) - _corner(x1, z0, c) + _corner(x0, z0, c)
    radiance = L / (w * h) if normalize else L
    expected = np.pi * radiance * F
    under = (x0 < 0) & (x1 > 0) & (z0 < 0) & (z1 > 0)
    assert 0.05 < under.mean() < 0.5  # points under the light and beside it
    np.testing.assert_allclose(E, np.repeat(expected[..., None], 3, -1), rtol=2e-3,
                               atol=1e-3 * expected.max())


def test_disk_light_irradiance_matches_the_closed_form(render_to, stage_dir):
    r, L, centre = 0.6, 5.0, np.array([-0.2, 1.2, 0.3])
    attrs = f"    float inputs:radius = {r}\n    float inputs:intensity = {L}"
    stage = floor_stage(stage_dir, _light("DiskLight", "Disk", attrs, tuple(centre)))
    P, E, _ = _floor_irradiance(render_to, stage)
    h = centre[1] - P[..., 1]
    a2 = (P[..., 0] - centre[0]) ** 2 + (P[..., 2] - centre[2]) ** 2
    # element parallel to a disk of radius r at height h, offset a from its axis
    X = h * h + a2 + r * r
    F = 0.5 * (1 - (h * h + a2 - r * r) / np.sqrt(X * X - 4 * a2 * r * r))
    expected = np.pi * L * F
    assert (a2 < r * r).mean() > 0.05 and (a2 > 4 * r * r).mean() > 0.2
    np.testing.assert_allclose(E, np.repeat(expected[..., None], 3, -1), rtol=2e-3,
                               atol=1e-3 * expected.max())


def _cone_irradiance(P, centre, r, L, n=64):
    """E = L int_cone max(n.w, 0) dw over the directions that hit the sphere, integrated on a
    polar grid of the cone (numpy, per point): independent of the renderer's cap formula."""
    to = centre - P
    d = np.linalg.norm(to, axis=-1)
    axis = to / d[..., None]
    sin_s = np.minimum(r / d, 1.0)
    cos_s = np.sqrt(1 - sin_s**2)
    # a frame around each axis
    helper = np.where(np.abs(axis[..., :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    t1 = np.cross(axis, helper)
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    t2 = np.cross(axis, t1)
    u = (np.arange(n) + 0.5) / n
    cos_t = 1 - u[:, None] * (1 - cos_s[None])  # uniform in solid angle
    sin_t = np.sqrt(np.maximum(0, 1 - cos_t**2))
    phi = 2 * np.pi * u
    E = np.zeros(len(P))
    for k in range(n):  # phi
        dirs = (cos_t[..., None] * axis[None] + sin_t[..., None] *
                (np.cos(phi[k]) * t1[None] + np.sin(phi[k]) * t2[None]))
        E += np.maximum(dirs[..., 1], 0).mean(axis=0)
    solid = 2 * np.pi * (1 - cos_s)
    return L * solid * E / n  # inside: the half of the directions around the centre's


def test_sphere_light_matches_its_exact_irradiance_above_and_below_the_horizon(render_to, stage_dir):
    """A sphere light cut by the floor: points beside it see it partly below their horizon, far
    points as a point light; inside it, the distance is held at the radius."""
    r, L, centre = 0.45, 4.0, np.array([0.2, 0.15, -0.1])
    attrs = f"    float inputs:radius = {r}\n    float inputs:intensity = {L}"
    stage = floor_stage(stage_dir, _light("SphereLight", "Ball", attrs, tuple(centre)))
    P, E, _ = _floor_irradiance(render_to, stage)
    flat = P.reshape(-1, 3)
    expected = _cone_irradiance(flat, centre, r, L).reshape(P.shape[:2])
    d = np.linalg.norm(flat - centre, axis=-1).reshape(P.shape[:2])
    elevation = np.arcsin(np.clip(centre[1] / d, -1, 1))
    crossing = (d > r) & (elevation < np.arcsin(np.minimum(r / d, 1)))
    assert (d <= r).mean() > 0.02 and crossing.mean() > 0.2
    err = np.abs(E - expected[..., None])
    assert err.max() < 4e-3 * expected.max()


def _oblique_stage(stage_dir, material_inputs: dict, light: str):
    camera = square_camera("(0, 2.2, 4.0)", -30, focal=35) + '''
def Mesh "Floor" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-6, 0, 6), (6, 0, 6), (6, 0, -6), (-6, 0, -6)]
    rel material:binding = </Looks/M>
}
'''
    looks = 'def Scope "Looks" {' + preview_material("M", **material_inputs) + "}\n"
    return write_stage(stage_dir, camera + looks + light)


def _specular(N, V, Ls, rough, f0, f90, specular):
    """The specular lobe times n.l (helpers.reference's, vectorized over light samples Ls
    (..., samples, 3), for one view V (3,) or one per pixel (pixels, 1, 3))."""
    H = V + Ls
    H /= np.linalg.norm(H, axis=-1, keepdims=True)
    n_l = np.maximum(Ls @ N, 0)
    n_e = np.maximum(V @ N, 0.0)
    n_h = np.maximum(H @ N, 0)
    fresnel = np.maximum(0, 1 - np.maximum((H * V).sum(-1), 0)) ** 5
    return ggx_lobe(n_l, n_e, n_h, fresnel, f0, f90, rough, specular) * n_l, fresnel


@pytest.mark.parametrize("rough, metallic, specular", [
    (0.25, 1, "spec"), (0.5, 1, "spec"), (0.8, 1, "spec"), (0.4, 0, "spec"), (0.25, 1, "storm")])
def test_ltc_specular_matches_monte_carlo_of_the_brdf(render_to, stage_dir, rough, metallic,
                                                      specular):
    """A white metal floor (F = 1, no diffuse) or a grey dielectric (Schlick Fresnel from 0.04,
    diffuse weighted by 1 - F) under a tilted rect light, seen at 20 to 60 degrees from the
    normal: each pixel against a stratified integral of the BRDF over the rectangle, the
    specification's lobe and Storm's, each shaded with the LTC table fitted to it."""
    w, h, L = 1.6, 0.9, 3.0
    centre = np.array([0.0, 1.0, -1.2])
    tilt = -60.0  # towards the camera: the light's reflection lands on the floor in view
    attrs = f"    float inputs:width = {w}\n    float inputs:height = {h}\n    float inputs:intensity = {L}"
    albedo = 1.0 if metallic else 0.5
    stage = _oblique_stage(stage_dir, {"diffuseColor": f"({albedo}, {albedo}, {albedo})",
                                       "metallic": metallic, "roughness": rough},
                           _light("RectLight", "Panel", attrs, tuple(centre), tilt))
    out, _ = render_to(stage, pipeline="deferred_basic", resolution="64x64",
                       overrides=["lighting.cutoff=1e-6", f"lighting.specular={specular}"])
    P = channels_by_name(out / "position.exr", ("P.x", "P.y", "P.z"))
    got = channels_by_name(out / "lighting.exr", ("R",))[..., 0]
    covered = channels_by_name(out / "lighting.exr", ("A",))[..., 0] > 0
    eye = np.array([0.0, 2.2, 4.0])
    a = math.radians(tilt)
    ux = np.array([1.0, 0, 0]) * (w / 2)
    uy = np.array([0, math.cos(a), math.sin(a)]) * (h / 2)
    n_light = -np.cross(ux, uy) / np.linalg.norm(np.cross(ux, uy))  # emission: local -Z
    s = (np.arange(48) + 0.5) / 48 * 2 - 1
    grid = centre + s[:, None, None] * ux + s[None, :, None] * uy  # 48 x 48 points on the light
    pts = grid.reshape(-1, 3)
    dA = (w * h) / len(pts)
    N = np.array([0.0, 1.0, 0.0])
    expected = np.zeros_like(got)
    ys, xs = np.nonzero(covered)
    for y, x in zip(ys[::3], xs[::3], strict=True):  # every third covered pixel
        p = P[y, x]
        to = pts - p
        d2 = (to * to).sum(-1)
        Ls = to / np.sqrt(d2)[:, None]
        cos_src = np.maximum(-(Ls @ n_light), 0)
        V = (eye - p) / np.linalg.norm(eye - p)
        f0 = 1.0 if metallic else 0.04  # ((1 - 1.5) / (1 + 1.5))^2 for ior 1.5
        f, fresnel = _specular(N, V, Ls, rough, f0, 1.0, specular)
        if not metallic:  # Storm's diffuse: albedo / pi weighted by 1 - F, times n.l
            f = f + albedo / np.pi * (1 - (f0 + (1 - f0) * fresnel)) * np.maximum(Ls @ N, 0)
        expected[y, x] = L * np.sum(f * cos_src / d2) * dA
    sampled = np.zeros_like(covered)
    sampled[ys[::3], xs[::3]] = True
    # LTC is an approximation: these bounds are its accuracy here, measured (docs/lights.md)
    _assert_highlight_within(got[sampled], expected[sampled], total=0.06, mean=0.03, largest=0.25)


def _assert_highlight_within(test, ref, total: float, mean: float, largest: float):
    """The shaded pixels against the lobe's integral: the highlight's sum (pixels above a tenth
    of the peak) within ``total`` of it, the errors' mean and largest within those fractions
    of the peak."""
    peak = ref.max()
    bright = ref > 0.1 * peak
    assert peak > 0.1 and bright.sum() > 20
    assert abs(test[bright].sum() / ref[bright].sum() - 1) < total
    assert np.abs(test - ref).mean() < mean * peak
    assert np.abs(test - ref).max() < largest * peak


SPOT = '''    float inputs:radius = 0.01
    float inputs:intensity = {L}
    float inputs:shaping:cone:angle = {cone}
    float inputs:shaping:cone:softness = {softness}
    float inputs:shaping:focus = {focus}
    color3f inputs:shaping:focusTint = (0.2, 0.5, 1.0)'''


def _point_irradiance(P, centre, intensity):
    """I cos / d^2 on the floor (exact for a sphere above the horizon) and the emission
    direction's angle from the light's axis (straight down)."""
    to = centre - P
    d2 = (to * to).sum(-1)
    cos_off = to[..., 1] / np.sqrt(d2)
    return intensity * cos_off / d2, np.arccos(np.clip(cos_off, -1, 1))


def test_spot_cone_softness_and_focus_follow_usdlux(render_to, stage_dir):
    """ShapingAPI per the UsdLux docs: focus |cos|^focus blended from focusTint to white, the
    cone cut at its angle, smoothed over the last `softness` of it."""
    L, cone, softness, focus, centre = 2.0e4, 28.0, 0.4, 3.0, np.array([0.1, 2.0, -0.1])
    attrs = SPOT.format(L=L, cone=cone, softness=softness, focus=focus)
    stage = floor_stage(stage_dir, _light("SphereLight", "Spot", attrs, tuple(centre),
                                          schemas="ShapingAPI"))
    P, E, _ = _floor_irradiance(render_to, stage)
    E0, theta = _point_irradiance(P, centre, L * math.pi * 0.01**2)
    ff = np.abs(np.cos(theta)) ** focus
    tint = np.array([0.2, 0.5, 1.0])
    focus_colour = tint * (1 - ff[..., None]) + ff[..., None]
    cut, start = math.radians(cone), math.radians(cone) * (1 - softness)
    t = np.clip((theta - start) / (cut - start), 0, 1)
    cone_f = np.where(theta > cut, 0.0, 1 - t * t * (3 - 2 * t))
    expected = E0[..., None] * focus_colour * cone_f[..., None]
    assert (cone_f == 0).mean() > 0.2 and ((cone_f > 0) & (cone_f < 1)).mean() > 0.05
    np.testing.assert_allclose(E, expected, rtol=5e-3, atol=2e-3 * expected.max())


def _ies_text(vertical, horizontal, candela, multiplier=1.0) -> str:
    rows = "\n".join(" ".join(f"{c:g}" for c in row) for row in candela)
    return (f"IESNA:LM-63-2002\n[TEST] usdrender\n[MANUFAC] none\nTILT=NONE\n"
            f"1 -1 {multiplier} {len(vertical)} {len(horizontal)} 1 2 0.1 0.1 0\n1.0 1.0 10\n"
            f"{' '.join(f'{v:g}' for v in vertical)}\n{' '.join(f'{h:g}' for h in horizontal)}\n"
            f"{rows}\n")


def _profile(theta_deg, phi_deg):
    """The test luminaire: a down light falling linearly to 0 at 60 degrees, brighter along
    local X (phi 0) than along Y (phi 90), piecewise linear between its knots."""
    base = np.interp(theta_deg, [0, 30, 60, 90], [100, 80, 0, 0])
    phi = np.abs(((phi_deg + 90) % 180) - 90)  # quadrant symmetry: 0..90
    return base * np.interp(phi, [0, 45, 90], [1.0, 0.7, 0.4])


def test_ies_profile_shapes_the_light_with_angle_scale_and_normalize(render_to, stage_dir):
    vertical = np.arange(0, 91, 5.0)
    horizontal = np.array([0, 45, 90.0])
    candela = _profile(vertical[None], horizontal[:, None])  # rows: horizontal angles
    (stage_dir / "lum.ies").write_text(_ies_text(vertical, horizontal, candela / 2, multiplier=2.0))
    L, centre, scale = 50.0, np.array([0.0, 2.0, 0.0]), 0.5  # narrowed to half its angles
    for normalize in (0, 1):
        sub = stage_dir / f"n{normalize}"
        sub.mkdir()
        (sub / "lum.ies").write_text((stage_dir / "lum.ies").read_text())
        attrs = (f"    float inputs:radius = 0.01\n    float inputs:intensity = {L}\n"
                 f"    asset inputs:shaping:ies:file = @lum.ies@\n"
                 f"    float inputs:shaping:ies:angleScale = {scale}\n"
                 f"    bool inputs:shaping:ies:normalize = {normalize}")
        stage = floor_stage(sub, _light("SphereLight", "Lamp", attrs, tuple(centre), schemas="ShapingAPI"))
        P, E, _ = _floor_irradiance(render_to, stage)
        E0, theta = _point_irradiance(P, centre, L * math.pi * 0.01**2)
        # light space: rotateX(-90) takes local X to world X and local Y to world -Z
        to_p = P - centre
        phi = np.degrees(np.arctan2(-to_p[..., 2], to_p[..., 0]))
        shaped = _profile(np.degrees(theta) / scale, phi)
        if normalize:  # by the mean intensity over the hemisphere the profile covers
            t = np.radians(np.linspace(0, 90, 901))
            p = np.radians(np.linspace(0, 360, 721))
            cd = _profile(np.degrees(t)[None], np.degrees(p)[:, None])
            power = np.trapezoid(np.trapezoid(cd * np.sin(t)[None], t, axis=1), p) / (2 * np.pi)
            shaped = shaped / power
        expected = E0 * shaped
        assert (shaped == 0).mean() > 0.1 and (np.abs(phi) < 20).any()
        np.testing.assert_allclose(E, np.repeat(expected[..., None], 3, -1), rtol=1e-2,
                                   atol=3e-3 * expected.max())


def test_ies_parser_reads_the_type_c_symmetries():
    from usdrender.scene.ies import THETA_SAMPLES, parse_ies

    vertical = [0, 45, 90]
    for horizontal, candela in (([0], [[10, 5, 0]]),
                                ([0, 90], [[10, 5, 0], [8, 4, 0]]),
                                ([0, 90, 180], [[10, 5, 0], [8, 4, 0], [6, 3, 0]]),
                                ([90, 180, 270], [[10, 5, 0], [8, 4, 0], [6, 3, 0]])):
        p = parse_ies(_ies_text(vertical, horizontal, candela))
        assert p.horizontal[0] == 0 and p.horizontal[-1] == 360
        assert p.grid.shape[0] == THETA_SAMPLES and p.peak == 10
        assert p.grid[0].max() == pytest.approx(10) and p.grid[-1].max() == 0
    # bilateral: 270 degrees mirrors 90
    p = parse_ies(_ies_text(vertical, [0, 90, 180], [[10, 5, 0], [8, 4, 0], [6, 3, 0]]))
    assert p.candela[list(p.horizontal).index(270)].tolist() == [8, 4, 0]


@pytest.mark.parametrize("text, why", [
    ("not an ies file", "no TILT"),
    ("IESNA\nTILT=NONE\n1 -1 1 3", "truncated header"),
    (_ies_text([0, 45, 90], [0], [[1, 2, 3]]).replace(" 1 2 0.1", " 2 2 0.1", 1), "type 2"),
    (_ies_text([0, 45, 90], [0], [[1, 2, 3]]).rsplit("\n", 2)[0], "candela values"),
])
def test_unreadable_ies_files_say_why(text, why):
    from usdrender.scene.ies import IesError, parse_ies

    with pytest.raises(IesError, match=why):
        parse_ies(text, "x.ies")


def _render_cli(stage, out, *extra):
    return subprocess.run([sys.executable, "-m", "usdrender", "render", str(stage), "-o", str(out),
                           "-p", "deferred_basic", "--res", "32x32", *extra],
                          capture_output=True, text=True, timeout=300)


BAD = '''
def RectLight "Flat" {
    float inputs:width = 0
}
def DiskLight "NoDisk" {
    float inputs:radius = 0
}
def CylinderLight "NoTube" {
    float inputs:length = -1
}
def RectLight "NanPanel" {
    float inputs:width = nan
}
def RectLight "Missing" {
    asset inputs:texture:file = @nowhere.png@
}
def SphereLight "BadIes" (prepend apiSchemas = ["ShapingAPI"]) {
    float inputs:radius = 0.1
    asset inputs:shaping:ies:file = @broken.ies@
}
'''


def test_bad_area_lights_warn_naming_light_and_file_and_fail_strict(render_to, stage_dir, tmp_path):
    (stage_dir / "broken.ies").write_text("IESNA\nTILT=NONE\n1 2 3\n")
    good = _light("RectLight", "Good", "    float inputs:intensity = 5")
    stage = floor_stage(stage_dir, good + BAD)
    out, manifest = render_to(stage, pipeline="deferred_basic", resolution="32x32")
    text = "\n".join(manifest["warnings"])
    assert manifest["scene"]["lights"] == 3  # Good, Missing (its colour), BadIes (unshaped)
    for name, why in (("Flat", "non-positive width or height"), ("NoDisk", "non-positive radius"),
                      ("NoTube", "non-positive length or radius"), ("NanPanel", "non-finite"),
                      ("Missing", "nowhere.png"), ("BadIes", "broken.ies")):
        line = next(w for w in manifest["warnings"] if w.startswith(f"/{name}:"))
        assert why in line, line
    for name in ("Flat", "NoDisk", "NoTube", "NanPanel"):
        assert str(stage) in next(w for w in manifest["warnings"] if w.startswith(f"/{name}:"))
    assert "light skipped" in text and "uses its colour" in text and "unshaped" in text
    strict = _render_cli(stage, tmp_path / "strict", "--strict")
    assert strict.returncode == 2 and "Traceback" not in strict.stderr
    assert not (tmp_path / "strict" / "beauty.exr").exists()


def test_rect_light_texture_colours_its_light(render_to, stage_dir):
    """A texture red on its left half (local -X) and green on its right: the floor under the
    left half is lit red, the right green; mean colour white over the whole."""
    img = np.zeros((8, 16, 3), np.float32)
    img[:, :8, 0] = 2.0
    img[:, 8:, 1] = 2.0
    write_exr(stage_dir / "panel.exr", img, ("R", "G", "B"), "float")
    attrs = ("    float inputs:width = 2\n    float inputs:height = 1\n    float inputs:intensity = 2\n"
             "    asset inputs:texture:file = @panel.exr@")
    stage = floor_stage(stage_dir, _light("RectLight", "Panel", attrs, (0.0, 0.6, 0.0)))
    P, E, manifest = _floor_irradiance(render_to, stage)
    left = (P[..., 0] < -0.5) & (P[..., 0] > -0.9) & (np.abs(P[..., 2]) < 0.3)
    right = (P[..., 0] > 0.5) & (P[..., 0] < 0.9) & (np.abs(P[..., 2]) < 0.3)
    assert left.sum() > 10 and right.sum() > 10
    assert (E[left, 0] > 3 * E[left, 1]).all() and (E[right, 1] > 3 * E[right, 0]).all()
    assert not any("panel.exr" in w for w in manifest["warnings"])


def test_light_multipliers_scale_diffuse_and_specular(render_to, stage_dir):
    """inputs:diffuse scales only the diffuse response and inputs:specular only the specular."""
    looks = {"diffuseColor": "(0.5, 0.5, 0.5)", "roughness": 0.3}
    images = {}
    for d, s in ((1, 1), (0.5, 1), (1, 0)):
        sub = stage_dir / f"{d}_{s}"
        sub.mkdir()
        attrs = (f"    float inputs:width = 1\n    float inputs:height = 1\n    float inputs:intensity = 4\n"
                 f"    float inputs:diffuse = {d}\n    float inputs:specular = {s}")
        stage = _oblique_stage(sub, looks, _light("RectLight", "Panel", attrs, (0.0, 1.0, -1.2), -60))
        out, _ = render_to(stage, pipeline="deferred_basic", resolution="48x48")
        images[d, s] = channels_by_name(out / "lighting.exr", ("R", "G", "B"))
    full, half_diffuse, no_spec = images[1, 1], images[0.5, 1], images[1, 0]
    spec = full - no_spec
    assert spec.max() > 0.05 * full.max()
    np.testing.assert_allclose(half_diffuse, spec + 0.5 * no_spec, atol=2e-3 * full.max())


def test_info_lists_each_light_with_type_size_shaping_and_texture(stage_dir):
    (stage_dir / "lum.ies").write_text(_ies_text([0, 45, 90], [0], [[10, 5, 0]]))
    write_exr(stage_dir / "panel.exr", np.ones((4, 4, 3), np.float32), ("R", "G", "B"), "float")
    lights = (_light("RectLight", "Panel", "    float inputs:width = 2\n    float inputs:height = 0.5\n"
                     "    asset inputs:texture:file = @panel.exr@")
              + _light("DiskLight", "Disk", "    float inputs:radius = 0.25")
              + _light("CylinderLight", "Tube", "    float inputs:length = 3\n    float inputs:radius = 0.1")
              + _light("SphereLight", "Spot", "    float inputs:radius = 0.05\n"
                       "    float inputs:shaping:cone:angle = 30\n"
                       "    float inputs:shaping:cone:softness = 0.2\n"
                       "    asset inputs:shaping:ies:file = @lum.ies@", schemas="ShapingAPI"))
    stage = floor_stage(stage_dir, lights)
    result = subprocess.run([sys.executable, "-m", "usdrender", "info", str(stage), "--json"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    info = {x["path"]: x for x in json.loads(result.stdout)["lights"]}
    assert info["/Panel"]["kind"] == "rect" and info["/Panel"]["width"] == pytest.approx(2)
    assert info["/Panel"]["height"] == pytest.approx(0.5) and info["/Panel"]["texture"].endswith("panel.exr")
    assert info["/Disk"]["kind"] == "disk" and info["/Disk"]["radius"] == pytest.approx(0.25)
    assert info["/Tube"]["length"] == pytest.approx(3) and info["/Tube"]["radius"] == pytest.approx(0.1)
    spot = info["/Spot"]["shaping"]
    assert spot["cone_angle"] == pytest.approx(30) and spot["cone_softness"] == pytest.approx(0.2)
    assert spot["ies"].endswith("lum.ies") and info["/Disk"]["shaping"] is None
    text = subprocess.run([sys.executable, "-m", "usdrender", "info", str(stage)], capture_output=True,
                          text=True, timeout=120, env={**os.environ, "COLUMNS": "300"}).stdout
    assert "/Tube (cylinder: length 3, radius 0.1)" in text and "cone_angle 30" in text


def _tube_side_irradiance(points, centre, axis, length, r, L, normal=(0.0, 1.0, 0.0)):
    """Irradiance at ``points`` (receivers of the given normal) from a cylinder's emitting
    side, each of its points counted where it faces the receiver and the receiver faces it
    (midpoint rule, 300 x 100 points)."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    b1 = np.cross(axis, [0.0, 0.0, 1.0] if abs(axis[2]) < 0.9 else [1.0, 0.0, 0.0])
    b1 /= np.linalg.norm(b1)
    b2 = np.cross(axis, b1)
    x = ((np.arange(300) + 0.5) / 300 - 0.5) * length
    phi = (np.arange(100) + 0.5) / 100 * 2 * np.pi
    n_s = (np.cos(phi)[:, None] * b1 + np.sin(phi)[:, None] * b2)  # outward normals
    pts = (np.asarray(centre) + x[:, None, None] * axis + r * n_s[None]).reshape(-1, 3)
    normals = np.tile(n_s, (len(x), 1))
    dA = length * 2 * np.pi * r / len(pts)
    out = np.empty(len(points))
    for i in range(0, len(points), 64):
        to = points[i:i + 64, None, :] - pts[None]
        d2 = (to * to).sum(-1)
        w = to / np.sqrt(d2)[..., None]
        cos_s = np.maximum((w * normals).sum(-1), 0)  # the side faces the point
        cos_r = np.maximum(-(w @ np.asarray(normal, float)), 0)
        out[i:i + 64] = L * dA * (cos_s * cos_r / d2).sum(-1)
    return out


@pytest.mark.parametrize("height, tilt", [(0.8, 0.0), (0.6, 40.0)])
def test_cylinder_light_irradiance_against_its_surface_integral(render_to, stage_dir, height, tilt):
    """A CylinderLight over the floor against a numpy integral over its side (the part facing
    each point): level at 0.8, its ends inside the view, and tilted 40 degrees so that its low
    end comes through the floor (the outline crosses the receivers' horizon). Its outline is
    the silhouette rectangle's long edges and the end rims' arcs: the rectangle alone, the ends
    cut square, was 3-4 % low beside it and up to 1.4 x beyond its ends (docs/lights.md)."""
    length, r, L = 2.0, 0.15, 6.0
    centre = np.array([0.2, height, -0.1])
    attrs = (f"    float inputs:length = {length}\n    float inputs:radius = {r}\n"
             f"    float inputs:intensity = {L}")
    tube = light_prim("CylinderLight", "Tube", attrs, tuple(centre), (0.0, 0.0, tilt))
    stage = floor_stage(stage_dir, tube)
    P, E, _ = _floor_irradiance(render_to, stage)
    axis = np.array([np.cos(np.radians(tilt)), np.sin(np.radians(tilt)), 0.0])  # local X turned about Z
    flat = P.reshape(-1, 3)[::29]
    expected = _tube_side_irradiance(flat, centre, axis, length, r, L)
    got = E.reshape(-1, 3)[::29, 0]
    along = (flat - centre) @ axis
    beyond = np.abs(along) > length / 2 + 0.05
    assert beyond.mean() > 0.05
    # points within 0.1 of the side (where the tilted tube meets the floor) are left out: the
    # midpoint rule's spacing, 7-9 mm, is no longer small there
    radial = np.linalg.norm((flat - centre) - along[:, None] * axis, axis=1)
    clear = (radial > r + 0.1) | (np.abs(along) > length / 2 + 0.1)
    lit = (expected > 0.02 * expected.max()) & clear
    rel = (got - expected) / np.maximum(expected, 1e-30)
    assert np.abs(rel[lit]).max() < 0.005  # measured: 0.0013 level, 0.0019 tilted
    assert np.abs(rel[lit & beyond]).max() < 0.005
    assert np.abs(got - expected)[clear].max() < 1e-3 * expected.max()


def _metal_floor(render_to, stage_dir, roughness: float, resolution: str, light: str):
    """A white metal floor of ``roughness`` under ``light`` through _oblique_stage's camera: its
    positions, its lighting (red) and where the floor covers the frame."""
    stage = _oblique_stage(stage_dir, {"diffuseColor": "(1, 1, 1)", "metallic": 1, "roughness": roughness},
                           light)
    out, _ = render_to(stage, pipeline="deferred_basic", resolution=resolution,
                       overrides=["lighting.cutoff=1e-6"])
    P = channels_by_name(out / "position.exr", ("P.x", "P.y", "P.z"))
    got = channels_by_name(out / "lighting.exr", ("R",))[..., 0]
    return P, got, channels_by_name(out / "lighting.exr", ("A",))[..., 0] > 0


def test_cylinder_light_specular_matches_the_lobe_over_its_side(render_to, stage_dir):
    """A white metal floor (roughness 0.5) under a short, thick tube, seen at 30 to 60 degrees:
    every third pixel against the lobe integrated over the tube's side (the part facing it),
    where its outline's end arcs count (docs/lights.md, "A CylinderLight's outline")."""
    length, r, L = 0.6, 0.25, 3.0
    centre = np.array([0.0, 0.35, -0.8])
    attrs = (f"    float inputs:length = {length}\n    float inputs:radius = {r}\n"
             f"    float inputs:intensity = {L}")
    P, got, covered = _metal_floor(render_to, stage_dir, 0.5, "48x48",
                                   light_prim("CylinderLight", "Tube", attrs, tuple(centre)))
    x = ((np.arange(96) + 0.5) / 96 - 0.5) * length
    phi = (np.arange(48) + 0.5) / 48 * 2 * np.pi
    n_s = np.stack([np.zeros_like(phi), np.cos(phi), np.sin(phi)], -1)  # outward normals
    pts = (centre + x[:, None, None] * np.array([1.0, 0.0, 0.0]) + r * n_s[None]).reshape(-1, 3)
    normals = np.tile(n_s, (len(x), 1))
    dA = length * 2 * np.pi * r / len(pts)
    ys, xs = np.nonzero(covered)
    ys, xs = ys[::3], xs[::3]
    p = P[ys, xs][:, None, :]  # (pixels, 1, 3)
    to = pts[None] - p
    d2 = (to * to).sum(-1)
    Ls = to / np.sqrt(d2)[..., None]
    cos_src = np.maximum(-(Ls * normals).sum(-1), 0)  # the side faces the pixel
    V = np.array([0.0, 2.2, 4.0]) - p
    V /= np.linalg.norm(V, axis=-1, keepdims=True)
    f, _ = _specular(np.array([0.0, 1.0, 0.0]), V, Ls, 0.5, 1.0, 1.0, "spec")
    ref = L * (f * cos_src / d2).sum(-1) * dA
    # measured: the sum 0.95 x (the LTC fit's own accuracy, as for the rect above), mean error
    # 0.0016 and largest 0.052 of the peak; with the rectangle alone 0.90 x, 0.0036 and 0.12
    _assert_highlight_within(got[ys, xs], ref, total=0.07, mean=0.0025, largest=0.08)


def _standing_panel(stage_dir, facing_x: bool):
    """A rect light standing on the floor's centre line facing +X (rotateY -90 turns its -Z to
    +X), or the same panel above the floor facing down."""
    attrs = "    float inputs:width = 1.0\n    float inputs:height = 0.6\n    float inputs:intensity = 20"
    rotate = (0.0, -90.0, 0.0) if facing_x else (-90.0, 0.0, 0.0)
    return floor_stage(stage_dir, light_prim("RectLight", "Panel", attrs, (0.0, 0.4, 0.0), rotate))


@pytest.mark.parametrize("quality", ["fast", "reference"])
@pytest.mark.parametrize("mode", ["tiled", "fullscreen"])
def test_a_point_behind_a_rect_light_gets_exactly_nothing(render_to, stage_dir, mode, quality):
    """The floor behind a panel's plane (x < 0) is exactly 0 in every mode and quality; in front
    it is lit."""
    stage = _standing_panel(stage_dir, facing_x=True)
    P, E, _ = _floor_irradiance(render_to, stage, [f"lighting.mode={mode}",
                                                   f"lighting.quality={quality}"])
    behind, front = P[..., 0] < -1e-3, P[..., 0] > 0.05
    assert behind.mean() > 0.3 and front.mean() > 0.3
    assert np.all(E[behind] == 0.0)
    assert (E[front][..., 0] > 0).mean() > 0.9


def test_light_lists_leave_a_rect_light_out_of_the_tiles_behind_it(stage_dir):
    """The tile lists hold a panel facing +X in the tiles on its lit side only: about half the
    entries of the same panel facing the whole floor (its range sphere covers it all)."""
    from usdrender.bench.lights import LightingRig
    from usdrender.gpu.context import create_context
    from usdrender.session import RenderSession
    from usdrender.timed_frames import TimedFrames

    ctx = create_context()
    entries = {}
    for facing_x in (True, False):
        folder = stage_dir / f"facing_x_{facing_x}"
        folder.mkdir()
        with RenderSession(ctx) as session:
            scene = TimedFrames(session).open(str(_standing_panel(folder, facing_x)))
        rig = LightingRig(ctx, scene, 64, 64)
        rig.image("tiled")
        entries[facing_x] = rig.stats["light_list_entries"]
        rig.release()
    ctx.release()
    assert entries[False] == 16  # the 4 x 4 tiles of 16 pixels
    assert 8 <= entries[True] <= 12  # the two columns of tiles at x > 0, and the next at most


SMALL_LIGHT = 1.0 / 512.0  # shaders/common/ltc.glsl: below this smallness, the first-order form factor
SMALL_ERROR = 0.75  # its error over smallness times the facing term (docs/lights.md, measured sup 0.74)


def test_small_lights_stay_within_the_bound_of_their_exact_integrals(render_to, stage_dir):
    """A small disk and a small rect over the floor, seen at 1.2 to 2.4 m (smallness s2 below
    SMALL_LIGHT everywhere): quality fast takes their first-order form factors, and differs from
    the reference's exact integrals by at most 0.75 s2 of each light's facing irradiance."""
    r, Ld, disk = 0.04, 2000.0, np.array([0.5, 1.5, -0.3])
    a, b, Lr, rect = 0.04, 0.03, 3000.0, np.array([-0.6, 1.2, 0.4])
    disk_attrs = f"    float inputs:radius = {r}\n    float inputs:intensity = {Ld}"
    rect_attrs = (f"    float inputs:width = {2 * a}\n    float inputs:height = {2 * b}\n"
                  f"    float inputs:intensity = {Lr}")
    lights = (_light("DiskLight", "Disk", disk_attrs, tuple(disk))
              + _light("RectLight", "Panel", rect_attrs, tuple(rect)))
    stage = floor_stage(stage_dir, lights)
    P, fast, _ = _floor_irradiance(render_to, stage)
    _, exact, _ = _floor_irradiance(render_to, stage, ["lighting.quality=reference"])
    d2_disk = ((P - disk) ** 2).sum(-1)
    d2_rect = ((P - rect) ** 2).sum(-1)
    s2_disk, s2_rect = 2 * r * r / d2_disk, (a * a + b * b) / d2_rect
    assert s2_disk.max() < SMALL_LIGHT and s2_rect.max() < SMALL_LIGHT
    facing_disk = np.pi * Ld * r * r / d2_disk  # the irradiance facing each light
    facing_rect = np.pi * Lr * 4 * a * b / (np.pi * d2_rect)
    bound = SMALL_ERROR * (s2_disk * facing_disk + s2_rect * facing_rect)
    err = np.abs(fast - exact).max(-1)
    # the lighting target is half float: most pixels round to the same value, and the two
    # roundings add up to one step (2^-10 of the value) on top of the bound
    assert (err > 0).mean() > 0.1  # the fast path was taken
    assert np.all(err <= bound + 2.0**-10 * exact.max(-1))


def test_a_small_sphere_lights_a_metal_within_the_bound_in_either_quality(render_to, stage_dir):
    """A small sphere over a rough metal floor: its specular through the first-order LTC form
    factor (fast) against the exact cap (reference), within 2^-9 of the highlight's peak."""
    attrs = "    float inputs:radius = 0.02\n    float inputs:intensity = 4000"
    stage = _oblique_stage(stage_dir, {"diffuseColor": "(1, 1, 1)", "metallic": 1, "roughness": 0.5},
                           _light("SphereLight", "Bulb", attrs, (0.0, 1.0, -1.5)))
    images = {}
    for quality in ("fast", "reference"):
        out, _ = render_to(stage, pipeline="deferred_basic", resolution="48x48",
                           overrides=["lighting.cutoff=1e-6", f"lighting.quality={quality}"])
        images[quality] = channels_by_name(out / "lighting.exr", ("R",))[..., 0]
    peak = images["reference"].max()
    err = np.abs(images["fast"] - images["reference"])
    assert peak > 0.05 and err.max() > 0
    assert err.max() <= SMALL_LIGHT * peak


def test_the_default_scene_holds_its_picture_in_quality_fast(render_to):
    """The default scene (sun, sphere lights, a softbox, the sky; shadows) through the default
    pipeline: quality fast against quality reference within the issue's FLIP bound."""
    from helpers.stages import DEFAULT_SCENE

    from usdrender.bench.quality import FLIP_MEAN_BOUND, FLIP_P99_BOUND, flip_stats
    from usdrender.output.images import read_image

    images = {}
    for quality in ("fast", "reference"):
        out, _ = render_to(DEFAULT_SCENE, resolution="64x36",
                           overrides=[f"lighting.quality={quality}", f"transparent.quality={quality}"])
        images[quality] = read_image(out / "beauty.png")[0][..., :3]  # float, 0..1
    assert images["reference"].mean() > 0.05
    stats = flip_stats(images["reference"], images["fast"])
    assert stats["flip_mean"] <= FLIP_MEAN_BOUND and stats["flip_p99"] <= FLIP_P99_BOUND, stats


# Floor strips side by side (x range, roughness, metallic) under one softbox, seen at grazing
# views beyond it: two grey dielectrics and a white metal
GRAZING_STRIPS = ((-6.0, -2.0, 0.2, 0), (-2.0, 2.0, 0.45, 0), (2.0, 6.0, 0.3, 1))


def _grazing_stage(stage_dir, eye, centre, w, L):
    body = square_camera(f"({eye[0]}, {eye[1]}, {eye[2]})", -8, focal=20)
    looks = []
    for i, (x0, x1, rough, metal) in enumerate(GRAZING_STRIPS):
        body += f'''
def Mesh "Floor{i}" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [({x0}, 0, 6), ({x1}, 0, 6), ({x1}, 0, -30), ({x0}, 0, -30)]
    rel material:binding = </Looks/M{i}>
}}
'''
        albedo = 1.0 if metal else 0.5
        looks.append(preview_material(f"M{i}", diffuseColor=f"({albedo}, {albedo}, {albedo})",
                                      metallic=metal, roughness=rough))
    attrs = f"    float inputs:width = {w}\n    float inputs:height = {w}\n    float inputs:intensity = {L}"
    body += 'def Scope "Looks" {' + "".join(looks) + "}\n"
    return write_stage(stage_dir, body + _light("RectLight", "Softbox", attrs, tuple(centre)))


def test_rect_light_specular_at_grazing_views_matches_the_lobe_integral(render_to, stage_dir):
    """The far floor beyond a softbox, seen at n.v 0.02 to 0.2 with the light on the viewer's
    side: each pixel against a 32 x 32 integral of the BRDF over the rectangle. The fitted
    cosines' tail there was 5 to 200 x the lobe, with the forward peak's Fresnel weight: the
    dielectric floors came out up to 500 x too bright, the metal 7 x in sum (docs/lights.md)."""
    w, L = 1.5, 3.0
    centre, eye = np.array([0.0, 1.5, 1.0]), np.array([0.0, 0.6, 4.0])
    out, _ = render_to(_grazing_stage(stage_dir, eye, centre, w, L), pipeline="deferred_basic",
                       resolution="64x64", overrides=["lighting.cutoff=1e-6"])
    P = channels_by_name(out / "position.exr", ("P.x", "P.y", "P.z"))
    got = channels_by_name(out / "lighting.exr", ("R",))[..., 0]
    covered = channels_by_name(out / "lighting.exr", ("A",))[..., 0] > 0
    s = (np.arange(32) + 0.5) / 32 * 2 - 1
    pts = (centre + s[:, None, None] * np.array([w / 2, 0, 0])
           + s[None, :, None] * np.array([0, 0, w / 2])).reshape(-1, 3)
    dA = w * w / len(pts)
    N = np.array([0.0, 1.0, 0.0])
    ys, xs = np.nonzero(covered)
    for x0, x1, rough, metallic in GRAZING_STRIPS:
        ref, test = [], []
        for y, x in zip(ys[::2], xs[::2], strict=True):
            p = P[y, x]
            if not x0 + 0.1 < p[0] < x1 - 0.1 or p[2] > centre[2] + 0.5:  # the far floor only
                continue
            to = pts - p
            d2 = (to * to).sum(-1)
            Ls = to / np.sqrt(d2)[:, None]
            V = (eye - p) / np.linalg.norm(eye - p)
            f0 = 1.0 if metallic else 0.04
            f, fresnel = _specular(N, V, Ls, rough, f0, 1.0, "spec")
            if not metallic:
                f = f + 0.5 / np.pi * (1 - (f0 + (1 - f0) * fresnel)) * np.maximum(Ls @ N, 0)
            ref.append(L * np.sum(f * np.maximum(Ls[:, 1], 0) / d2) * dA)
            test.append(got[y, x])
        ratio = np.array(test) / np.array(ref)
        assert len(ratio) > 30
        if metallic:  # the specular alone: the tail's correction is an estimate
            assert ratio.min() > 0.4 and ratio.max() < 1.1 and 0.5 < sum(test) / sum(ref) < 1.1
        else:  # the diffuse and the specular: right to a few per cent
            assert np.abs(ratio - 1).max() < 0.05


def test_shaped_disk_applies_its_cone_per_point_of_the_emitter(render_to, stage_dir):
    """A wide DiskLight with a 30 degree cone (softness 0.15) over the floor: its irradiance
    against an integral over the disk (32 x 32 points) with the cone taken at each point's own
    emission direction, as UsdLux's reference does."""
    r, L, centre, cone, softness = 0.5, 4.0, np.array([0.2, 1.3, -0.1]), 30.0, 0.15
    attrs = (f"    float inputs:radius = {r}\n    float inputs:intensity = {L}\n"
             f"    float inputs:shaping:cone:angle = {cone}\n"
             f"    float inputs:shaping:cone:softness = {softness}")
    stage = floor_stage(stage_dir, _light("DiskLight", "Spot", attrs, tuple(centre), schemas="ShapingAPI"))
    P, E, _ = _floor_irradiance(render_to, stage)
    rho = np.sqrt((np.arange(32) + 0.5) / 32) * r  # equal areas
    phi = (np.arange(32) + 0.5) / 32 * 2 * np.pi
    q = centre + np.stack([np.outer(rho, np.cos(phi)), np.zeros((32, 32)), np.outer(rho, np.sin(phi))],
                          -1).reshape(-1, 3)
    dA = np.pi * r * r / len(q)
    cut, start = math.radians(cone), math.radians(cone) * (1 - softness)
    expected = np.zeros(P.shape[:2])
    for y in range(0, P.shape[0], 3):  # every third row
        to = q[None] - P[y][:, None]  # (pixels, emitter points, 3)
        d2 = (to * to).sum(-1)
        cos_emit = to[..., 1] / np.sqrt(d2)  # the emission angle at each point, from -Z (down)
        theta = np.arccos(np.clip(cos_emit, -1, 1))
        t = np.clip((theta - start) / (cut - start), 0, 1)
        weight = np.where(theta > cut, 0.0, 1 - t * t * (3 - 2 * t))
        expected[y] = L * (weight * cos_emit * cos_emit / d2).sum(-1) * dA  # both cosines: floor up
    got = E[::3, :, 0]
    edge = (expected[::3] > 0.05 * expected.max()) & (expected[::3] < 0.8 * expected.max())
    assert edge.sum() > 50 and (expected[::3] < 1e-3 * expected.max()).mean() > 0.2
    # the edge's spread is matched by its variance (docs/lights.md): 4.4 % of the peak at most
    # here; the centre's direction alone is 25 % off
    np.testing.assert_allclose(got, expected[::3], rtol=0, atol=0.06 * expected.max())


def test_sphere_light_specular_in_the_lobes_tail_matches_the_lobe_integral(render_to, stage_dir):
    """A white metal floor (roughness 0.3) seen from above, a sphere light low beside the view:
    where the light sits over 40 degrees from the mirror direction, in the GGX lobe's tail, the
    fitted cosine falls off faster than the lobe (and is 0 where the light is below the
    cosine's horizon): each pixel against an integral of the lobe over the sphere's solid angle
    (docs/lights.md, "Grazing views: the fitted cosine's tail")."""
    r, L, centre = 0.25, 60.0, np.array([-1.6, 0.35, -0.6])
    attrs = f"    float inputs:radius = {r}\n    float inputs:intensity = {L}"
    P, got, covered = _metal_floor(render_to, stage_dir, 0.3, "32x32",
                                   _light("SphereLight", "Bulb", attrs, tuple(centre)))
    eye, N = np.array([0.0, 2.2, 4.0]), np.array([0.0, 1.0, 0.0])
    p = P[covered]
    test = got[covered]
    to, V = centre - p, eye - p
    V /= np.linalg.norm(V, axis=-1, keepdims=True)
    d = np.linalg.norm(to, axis=-1, keepdims=True)
    w = to / d
    cos_max = np.sqrt(1 - (r / d) ** 2)  # (pixels, 1)
    t1 = np.cross(w, [0.0, 0.0, 1.0])
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    t2 = np.cross(w, t1)
    u = (np.arange(24) + 0.5) / 24
    cos_t = 1 - u[:, None] * (1 - cos_max[:, None, :])  # uniform over the cap's solid angle
    sin_t = np.sqrt(1 - cos_t**2)
    phi = 2 * np.pi * u[None, None, :]
    Ls = ((np.cos(phi) * sin_t)[..., None] * t1[:, None, None] + (np.sin(phi) * sin_t)[..., None]
          * t2[:, None, None] + cos_t[..., None] * w[:, None, None]).reshape(len(p), -1, 3)
    f, _ = _specular(N, V[:, None], Ls, 0.3, 1.0, 1.0, "spec")
    ref = L * f.mean(-1) * 2 * np.pi * (1 - cos_max[:, 0])
    mirror = 2 * (V @ N)[:, None] * N - V
    off_mirror = np.degrees(np.arccos(np.clip((mirror * w).sum(-1), -1, 1)))
    tail = (off_mirror > 40) & (ref > 1e-3)
    assert tail.sum() > 100 and off_mirror.max() > 80
    ratio = test[tail] / ref[tail]
    # before: 0.11 to 1.59 x the integral, median 0.56; now 0.70 to 1.19 (the highest under the
    # light, whose cap spans a steep part of the tail), median 1.02
    assert np.median(np.abs(ratio - 1)) < 0.05, np.percentile(ratio, [0, 5, 50, 95, 100])
    assert np.percentile(ratio, 5) > 0.85 and ratio.max() < 1.3, np.percentile(ratio, [0, 5, 50, 95, 100])
