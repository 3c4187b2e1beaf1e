"""Shadows (docs/lights.md, Shadows) against geometry, not against themselves: the umbra of a
sphere under a small light against the analytic cone's section, a rect light's penumbra
against similar triangles, an unoccluded plane at 80 degrees against the same render
without shadows, a shadow stripe along a long floor across every cascade, ShadowAPI inputs,
the pipeline switch and the budget. Each compares the lit floor with shadows on against the
same stage's lighting with shadows off (or without the occluder)."""

import json
import math

import numpy as np
import pytest
from helpers.stages import FLOOR_VIEW, light_prim, preview_material, square_camera, write_stage

from usdrender.output.images import channels_by_name

pytestmark = pytest.mark.gl

DIFFUSE = ["lighting.shading_model=blinn_phong", "lighting.specular_strength=0",
           "lighting.cutoff=1e-6"]
LOOKS = 'def Scope "Looks" {' + preview_material("Floor", diffuseColor="(0.5, 0.5, 0.5)") + "}\n"
OFF = ["lighting.shadows.enable=false"]


def _ball(centre, radius) -> str:
    return f'''
def Sphere "Ball" {{
    double radius = {radius}
    double3 xformOp:translate = ({", ".join(f"{c:g}" for c in centre)})
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
'''


def _box(name: str, lo, hi) -> str:
    """An axis-aligned box as a mesh (outward faces)."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    pts = [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0),
           (x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)]
    faces = [0, 3, 2, 1, 4, 5, 6, 7, 0, 1, 5, 4, 2, 3, 7, 6, 1, 2, 6, 5, 0, 4, 7, 3]
    return f'''
def Mesh "{name}" {{
    int[] faceVertexCounts = [4, 4, 4, 4, 4, 4]
    int[] faceVertexIndices = {faces}
    point3f[] points = [{", ".join(f"({x:g}, {y:g}, {z:g})" for x, y, z in pts)}]
    uniform token subdivisionScheme = "none"
}}
'''


def _sun(elevation: float, azimuth: float = 0.0, angle: float = 0.5, extra: str = "") -> str:
    """A normalized DistantLight (E = 3) travelling down at ``elevation`` degrees, towards +x
    turned by ``azimuth`` about +y."""
    attrs = (f"    float inputs:intensity = 3\n    bool inputs:normalize = 1\n"
             f"    float inputs:angle = {angle}\n{extra}")
    # -Z tilted down about x, then turned to +x about y
    return light_prim("DistantLight", "Sun", attrs, rotate=(-elevation, -90.0 + azimuth, 0.0))


def _sun_travel(elevation: float, azimuth: float = 0.0) -> np.ndarray:
    from pxr import Gf

    m = Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(1, 0, 0), -elevation)) * \
        Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(0, 1, 0), -90.0 + azimuth))
    return np.array(m.TransformDir(Gf.Vec3d(0, 0, -1)).GetNormalized())


def _render(render_to, stage, resolution: str, overrides=()):
    out, _ = render_to(stage, pipeline="deferred_basic", resolution=resolution,
                       overrides=[*DIFFUSE, *overrides])
    rgb = channels_by_name(out / "lighting.exr", ("R", "G", "B"))
    P = channels_by_name(out / "position.exr", ("P.x", "P.y", "P.z"))
    return rgb, P, json.loads((out / "render.json").read_text())


def _ratio(render_to, stage, resolution: str, on=(), off=()):
    """Floor pixels' lighting with shadows over the lighting without: 1 lit, 0 in umbra."""
    shadowed, P, manifest = _render(render_to, stage, resolution, on)
    plain, _, _ = _render(render_to, stage, resolution, [*OFF, *off])
    floor = (np.abs(P[..., 1]) < 1e-4) & (plain.max(axis=-1) > 1e-6)
    ratio = np.where(floor[..., None], shadowed / np.maximum(plain, 1e-30), 1.0)
    return ratio, P, floor, manifest


def _ray_hits_box(P: np.ndarray, to_light: np.ndarray, lo, hi) -> np.ndarray:
    """Whether the ray from each point towards the light meets the box (slab test)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / np.where(np.abs(to_light) > 1e-12, to_light, 1e-12)
        t0 = (np.asarray(lo) - P) * inv
        t1 = (np.asarray(hi) - P) * inv
    near = np.minimum(t0, t1).max(axis=-1)
    far = np.maximum(t0, t1).min(axis=-1)
    return (far >= np.maximum(near, 0.0))


def test_sphere_shadow_under_a_small_sphere_light_is_the_analytic_umbra(render_to, stage_dir):
    """The floor points whose segment to a (nearly point) light passes through the ball: the
    section of the light's tangent cone by the floor, an ellipse. IoU of the rendered shadow
    (lit below half) with it >= 0.95, through the light's cube map."""
    light, centre, radius = np.array([0.7, 2.6, 0.35]), np.array([0.0, 0.8, 0.0]), 0.3
    attrs = "    float inputs:intensity = 40000\n    float inputs:radius = 0.005"
    stage = write_stage(stage_dir, FLOOR_VIEW + LOOKS + _ball(centre, radius)
                        + light_prim("SphereLight", "Bulb", attrs, translate=light))
    ratio, P, floor, manifest = _ratio(render_to, stage, "160x160",
                                       on=["lighting.shadows.cube_size=1024"])
    assert manifest["stats"]["shadows"]["shadowed"] == 1
    seg = P - light  # from the light to each floor point
    t = np.clip(np.sum((centre - light) * seg, axis=-1) / np.sum(seg * seg, axis=-1), 0.0, 1.0)
    closest = light + seg * t[..., None]
    umbra = floor & (np.linalg.norm(closest - centre, axis=-1) < radius)
    rendered = floor & (ratio[..., 0] < 0.5)
    assert umbra.sum() > 800  # a shadow of tens of pixels across
    iou = (umbra & rendered).sum() / (umbra | rendered).sum()
    assert iou >= 0.95, iou


@pytest.mark.parametrize("light", ["spot", "distant"])
def test_a_plates_shadow_is_where_the_rays_to_a_point_like_light_meet_it(render_to, stage_dir, light):
    """A thin plate over the floor under a point-like spot light (a perspective map) or a
    sun of a tiny angle (cascades): the shadow is where each floor point's ray to the light
    meets the plate (IoU >= 0.9: the shadow loses about a pixel along its edge to the bias,
    as it did before), from depth-only maps whose window depths the lookups turn
    back into distances (the maps held distances before)."""
    lo, hi = (-0.6, 0.9, -0.4), (0.5, 0.92, 0.7)
    if light == "spot":
        at = np.array([0.4, 2.4, 0.2])
        attrs = ("    float inputs:intensity = 40000\n    float inputs:radius = 0.002\n"
                 "    float inputs:shaping:cone:angle = 50")
        prim = light_prim("SphereLight", "Spot", attrs, translate=at, rotate=(-90.0, 0.0, 0.0),
                          schemas="ShapingAPI")
        maps = 1
    else:
        prim, maps = _sun(62.0, azimuth=20.0, angle=0.02), 4
    stage = write_stage(stage_dir, FLOOR_VIEW + LOOKS + _box("Plate", lo, hi) + prim)
    ratio, P, floor, manifest = _ratio(render_to, stage, "96x96")
    assert manifest["stats"]["shadows"]["maps"] == maps
    to_light = at - P if light == "spot" else np.broadcast_to(-_sun_travel(62.0, 20.0), P.shape)
    expected = floor & _ray_hits_box(P, to_light, lo, hi)
    rendered = floor & (ratio[..., 0] < 0.5)
    assert expected.sum() > 300
    iou = (expected & rendered).sum() / (expected | rendered).sum()
    assert iou >= 0.9, iou


def test_rect_light_penumbra_width_matches_similar_triangles(render_to, stage_dir):
    """A square RectLight of side w at height H over a strip at height h: the penumbra on the
    floor beside the strip's edge is w h / (H - h) wide (the light's side projected through
    the edge), rising linearly; its 10-90 % width is 0.8 of that, within 20 %."""
    w, H, h = 1.0, 3.0, 0.5
    light = np.array([-1.5, H, 0.0])
    attrs = f"    float inputs:intensity = 20\n    float inputs:width = {w}\n    float inputs:height = {w}"
    stage = write_stage(stage_dir, FLOOR_VIEW + LOOKS
                        + _box("Strip", (-0.2, h - 0.02, -3.0), (0.2, h, 3.0))
                        + light_prim("RectLight", "Panel", attrs, translate=light, rotate=(-90, 0, 0)))
    ratio, P, floor, _ = _ratio(render_to, stage, "192x192", on=["lighting.shadows.local_size=1024"])
    edge = light[0] + (0.2 - light[0]) * H / (H - h)  # the strip's right edge seen from the centre
    expected = w * h / (H - h)
    band = floor & (np.abs(P[..., 2]) < 0.3) & (P[..., 0] > edge - expected) & (P[..., 0] < edge + expected)
    x, r = P[..., 0][band], ratio[..., 0][band]
    order = np.argsort(x)
    x, r = x[order], r[order]
    # the ramp's 10 % and 90 % crossings, from the points around each (the ramp rises with x)
    x10, x90 = np.interp(0.1, r, x), np.interp(0.9, r, x)
    assert r[:5].max() < 0.1 and r[-5:].min() > 0.9  # umbra on one side, lit on the other
    width = x90 - x10
    assert width == pytest.approx(0.8 * expected, rel=0.2), (width, 0.8 * expected)


@pytest.mark.parametrize("light", ["distant", "sphere"])
def test_no_acne_at_80_degrees_and_contact_shadows_stay(render_to, stage_dir, light):
    """Light reaching the floor 80 degrees from its normal: every floor point the box does not
    hide is as lit as without shadows; the floor just behind the box's foot is in shadow."""
    box_lo, box_hi = (0.3, 0.0, -0.4), (0.7, 0.4, 0.4)
    if light == "distant":
        rig = _sun(10.0, angle=0.5)
        to_light = -_sun_travel(10.0)
    else:  # 80 degrees at the box: low and far to the side, a cube map
        source = np.array([3.8, 0.6, 0.0])
        rig = light_prim("SphereLight", "Bulb", "    float inputs:intensity = 400\n"
                     "    float inputs:radius = 0.02", translate=source)
        to_light = None
    stage = write_stage(stage_dir, FLOOR_VIEW + LOOKS + _box("Box", box_lo, box_hi) + rig)
    ratio, P, floor, _ = _ratio(render_to, stage, "128x128")
    direction = np.broadcast_to(to_light, P.shape) if to_light is not None else source - P
    grow = np.array([0.06, 0.06, 0.06])
    near_shadow = _ray_hits_box(P, direction, np.asarray(box_lo) - grow, np.asarray(box_hi) + grow)
    lit = floor & ~near_shadow
    if light == "sphere":  # the ray's angle on the floor by the box: about 80 degrees
        d = source - np.array([0.7, 0.0, 0.0])
        assert math.degrees(math.acos(d[1] / np.linalg.norm(d))) == pytest.approx(80, abs=1.5)
    assert lit.sum() > 0.5 * floor.sum()
    assert ratio[lit].min() > 0.98, ratio[lit].min()
    # contact: a thin band of floor right behind the box's face turned from the light
    towards = (to_light if to_light is not None else source)[0]
    beyond = box_lo[0] - P[..., 0] if towards > 0 else P[..., 0] - box_hi[0]
    foot = floor & (beyond > 0.01) & (beyond < 0.06) & (np.abs(P[..., 2]) < 0.3)
    assert foot.sum() > 10
    assert ratio[..., 0][foot].max() < 0.5


def test_cascades_leave_no_gap_along_a_long_floor(render_to, stage_dir):
    """A low camera looks down a 120-unit floor with a long rail on it, the sun from the side:
    the rail's shadow is there all along, across every cascade, and the floor beside it lit."""
    from usdrender.gpu.shadow_plan import cascade_splits

    camera = square_camera("(0, 3, 12)", -12, focal=18)
    floor = '''
def Mesh "Floor" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-8, 0, 20), (8, 0, 20), (8, 0, -100), (-8, 0, -100)]
    rel material:binding = </Looks/Floor>
}
'''
    lo, hi = (-0.3, 0.0, -95.0), (0.3, 1.0, 10.0)
    stage = write_stage(stage_dir, camera + floor + LOOKS + _box("Rail", lo, hi) + _sun(40.0))
    ratio, P, on_floor, manifest = _ratio(render_to, stage, "128x128")
    to_light = np.broadcast_to(-_sun_travel(40.0), P.shape)
    inner = _ray_hits_box(P, to_light, np.add(lo, (0.05, 0, 0)), np.subtract(hi, (0.05, 0.05, 0.5)))
    outer = _ray_hits_box(P, to_light, np.subtract(lo, (0.25, 0, 0)), np.add(hi, (0.25, 0.25, 0.5)))
    shadow = on_floor & inner
    lit = on_floor & ~outer & (P[..., 2] > -95)
    assert shadow.sum() > 200
    assert ratio[..., 0][shadow].max() < 0.5
    assert ratio[..., 0][lit].min() > 0.9
    # the checked shadow crosses every cascade boundary (the camera sees 1 to 100 units)
    depth = 12.0 - P[..., 2][shadow]
    assert manifest["stats"]["shadows"]["maps"] == 4
    splits = cascade_splits(1.0, 100.0, 4, 0.75)
    for a, b in zip(splits[:-1], splits[1:], strict=True):
        assert ((depth > a) & (depth < b)).sum() > 5, (a, b)


def _ball_under_sun(stage_dir, extra_sun: str = "", ball: bool = True):
    body = FLOOR_VIEW + LOOKS + (_ball((0.0, 0.6, 0.0), 0.35) if ball else "")
    return write_stage(stage_dir, body + _sun(55.0, angle=1.0, extra=extra_sun),
                       name="ball.usda" if ball else "floor.usda")


def test_switches_and_shadow_colour(render_to, stage_dir):
    """`lighting.shadows.enable: false` and ShadowAPI `inputs:shadow:enable = 0` both give
    the floor the light it gets without the ball; shadow:color is what the umbra keeps."""
    stage = _ball_under_sun(stage_dir)
    without_ball, P0, _ = _render(render_to, _ball_under_sun(stage_dir, ball=False), "96x96")
    shadowed, P, manifest = _render(render_to, stage, "96x96")
    off, _, off_manifest = _render(render_to, stage, "96x96", OFF)
    floor = np.abs(P[..., 1]) < 1e-4
    assert np.abs(off - without_ball)[floor].max() < 1e-4 * without_ball.max()
    # nothing can cast: the shadows pass offers no maps, so it is culled and never runs
    assert "shadows" in off_manifest["pipeline"]["culled"] and "shadows" not in off_manifest["stats"]
    assert "shadows" not in off_manifest["timings_ms"]["passes"]
    umbra = floor & (shadowed.max(axis=-1) < 1e-3 * without_ball.max())
    assert umbra.sum() > 100 and manifest["stats"]["shadows"]["shadowed"] == 1
    no_cast = write_stage(stage_dir, FLOOR_VIEW + LOOKS + _ball((0.0, 0.6, 0.0), 0.35)
                          + _sun(55.0, angle=1.0, extra="    bool inputs:shadow:enable = 0\n"),
                          name="nocast.usda")
    no_cast_rgb, _, no_cast_manifest = _render(render_to, no_cast, "96x96")
    assert np.abs(no_cast_rgb - off).max() == 0.0
    assert "shadows" in no_cast_manifest["pipeline"]["culled"]
    tint = (0.2, 0.5, 0.8)
    tinted = write_stage(stage_dir, FLOOR_VIEW + LOOKS + _ball((0.0, 0.6, 0.0), 0.35)
                         + _sun(55.0, angle=1.0, extra=f"    color3f inputs:shadow:color = {tint}\n"),
                         name="tinted.usda")
    tinted_rgb, _, _ = _render(render_to, tinted, "96x96")
    ratio = tinted_rgb[umbra] / off[umbra]
    np.testing.assert_allclose(ratio, np.broadcast_to(tint, ratio.shape), atol=0.02)
    lit = floor & (shadowed.min(axis=-1) > 0.999 * off.min(axis=-1))
    np.testing.assert_allclose(tinted_rgb[lit], off[lit], rtol=2e-3)


def test_shadow_distance_and_falloff(render_to, stage_dir):
    """shadow:distance limits how far from its caster a shadow reaches; shadow:falloff fades it
    over the zone before that distance. A shadow map sees the caster's side facing the light:
    from the middle of the ball's shadow that is 0.6 / sin(55) + 0.35 = 1.08 up the sun's
    ray. A distance of 0.1 removes the shadow, 5 keeps it whole, and a distance of 2 with a
    falloff zone of 2 lets (2 - 1.08) / 2 of the shadow stay."""
    def umbra_level(extra: str) -> float:
        stage = write_stage(stage_dir, FLOOR_VIEW + LOOKS + _ball((0.0, 0.6, 0.0), 0.35)
                            + _sun(55.0, angle=1.0, extra=extra), name="distance.usda")
        rgb, P, _ = _render(render_to, stage, "64x64")
        off, _, _ = _render(render_to, stage, "64x64", OFF)
        floor = (np.abs(P[..., 1]) < 1e-4)
        centre = floor & (np.hypot(P[..., 0] - 0.42, P[..., 2]) < 0.1)
        return float((rgb[centre] / off[centre]).mean())

    assert umbra_level("    float inputs:shadow:distance = 5\n") < 0.01
    assert umbra_level("    float inputs:shadow:distance = 0.1\n") == pytest.approx(1.0, abs=1e-4)
    faded = umbra_level("    float inputs:shadow:distance = 2\n    float inputs:shadow:falloff = 2\n")
    gap = 0.6 / math.sin(math.radians(55)) + 0.35
    assert faded == pytest.approx(1.0 - (2.0 - gap) / 2.0, abs=0.04)
    gamma = umbra_level("    float inputs:shadow:distance = 2\n    float inputs:shadow:falloff = 2\n"
                        "    float inputs:shadow:falloffGamma = 2\n")
    assert gamma == pytest.approx(1.0 - ((2.0 - gap) / 2.0) ** 2, abs=0.04)


def test_budget_keeps_the_brightest_lights_and_counts_the_rest(render_to, stage_dir):
    lights = "".join(light_prim("SphereLight", f"L{i}", f"    float inputs:intensity = {k}\n"
                            "    float inputs:radius = 0.05", translate=(x, 2.0, 0.0))
                     for i, (k, x) in enumerate([(5, -1.0), (50, 0.0), (20, 1.0)]))
    stage = write_stage(stage_dir, FLOOR_VIEW + LOOKS + _ball((0.0, 0.6, 0.0), 0.3) + lights)
    _, _, manifest = _render(render_to, stage, "64x64", ["lighting.shadows.budget=2"])
    stats = manifest["stats"]["shadows"]
    assert stats["shadowed"] == 2 and stats["unshadowed_over_budget"] == 1
    assert stats["lights"] == ["/L1", "/L2"] and stats["maps"] == 12  # two cube maps


def test_shadow_api_is_read_into_the_light_set_and_listed_by_info(stage_dir):
    from helpers.cli import invoke

    from usdrender.scene import extract_scene, open_stage, resolve_time

    lights = (light_prim("SphereLight", "Soft", "    float inputs:radius = 0.1\n"
                     "    color3f inputs:shadow:color = (0.1, 0.2, 0.3)\n"
                     "    float inputs:shadow:distance = 4\n    float inputs:shadow:falloff = 1.5\n"
                     "    float inputs:shadow:falloffGamma = 2", schemas="ShadowAPI")
              + light_prim("RectLight", "NoCast", "    bool inputs:shadow:enable = 0")
              + _sun(45.0))
    path = write_stage(stage_dir, FLOOR_VIEW + LOOKS + lights)
    stage = open_stage(str(path))
    scene = extract_scene(stage, resolve_time(stage, None), stage_path=str(path))
    by_path = {p: i for i, p in enumerate(scene.lights.paths)}
    soft, no_cast, sun = by_path["/Soft"], by_path["/NoCast"], by_path["/Sun"]
    ls = scene.lights
    assert ls.shadow_enable.tolist() == [1.0 if i != no_cast else 0.0 for i in range(3)]
    np.testing.assert_allclose(ls.shadow_color[soft], (0.1, 0.2, 0.3), rtol=1e-6)
    assert (ls.shadow_distance[soft], ls.shadow_falloff[soft], ls.shadow_falloff_gamma[soft]) == (4, 1.5, 2)
    # the schema's fallbacks: black, no distance limit, no falloff, gamma 1
    assert ls.shadow_color[sun].tolist() == [0, 0, 0] and ls.shadow_distance[sun] == -1.0
    assert ls.shadow_falloff[sun] == -1.0 and ls.shadow_falloff_gamma[sun] == 1.0
    assert ls.angle[sun] == pytest.approx(math.radians(0.25))  # half of inputs:angle
    result = invoke("info", path, "--json")
    assert result.returncode == 0, result.stderr
    info = {x["path"]: x["shadow"] for x in json.loads(result.stdout)["lights"]}
    assert info["/NoCast"] == {"enable": False}
    assert info["/Soft"] == {"enable": True, "color": pytest.approx([0.1, 0.2, 0.3]), "distance": 4.0,
                             "falloff": 1.5, "falloff_gamma": 2.0}
    assert info["/Sun"]["distance"] is None and info["/Sun"]["color"] == [0, 0, 0]
    text = invoke("info", path, env={"COLUMNS": "300"}).stdout
    assert "no shadows" in text and "distance 4, falloff 1.5 (gamma 2)" in text


def test_shadow_aov_is_the_lit_fraction_of_the_most_importantlight_prim(render_to, stage_dir):
    """shadow.exr: Y is the sun's lit fraction (it comes first), and a requested sphere
    light's own channel is its lit fraction; both against the lighting ratio."""
    bulb = light_prim("SphereLight", "Bulb", "    float inputs:intensity = 2000\n"
                  "    float inputs:radius = 0.01", translate=(-0.8, 2.0, 0.3))
    stage = write_stage(stage_dir, FLOOR_VIEW + LOOKS + _ball((0.0, 0.6, 0.0), 0.35)
                        + _sun(55.0, angle=1.0) + bulb)
    out, _ = render_to(stage, pipeline="deferred_basic", resolution="64x64",
                       overrides=[*DIFFUSE, "aovs=[lighting, shadow, position]",
                                  "lighting.shadows.aov_lights=[/Bulb]"])
    shadow = channels_by_name(out / "shadow.exr", ("Y", "Bulb"))
    P = channels_by_name(out / "position.exr", ("P.x", "P.y", "P.z"))
    floor = np.abs(P[..., 1]) < 1e-4
    centre = np.array([0.0, 0.6, 0.0])

    def hidden(to_light, radius):  # the ray from each point towards the light meets the ball
        d = to_light / np.linalg.norm(to_light, axis=-1, keepdims=True)
        along = np.sum((centre - P) * d, axis=-1)
        miss = np.linalg.norm(centre - P - d * along[..., None], axis=-1)
        return (along > 0) & (miss < radius)

    sun = -_sun_travel(55.0)
    bulb_at = np.array([-0.8, 2.0, 0.3])
    for channel, to_light in ((0, np.broadcast_to(sun, P.shape)), (1, bulb_at - P)):
        inside, outside = floor & hidden(to_light, 0.3), floor & ~hidden(to_light, 0.4)
        assert inside.sum() > 20 and outside.sum() > 1000
        assert shadow[..., channel][inside].max() < 0.05
        assert shadow[..., channel][outside].min() > 0.95
    assert shadow[..., 1][floor].max() == 1.0


def test_a_bulb_inside_its_sphere_light_does_not_hide_it(render_to, stage_dir):
    """Geometry inside a SphereLight's radius (a lamp's glass, as in scenes/default.usda) lies
    within the light: its cube map starts past the radius, so the floor is lit as without it."""
    bulb = light_prim("SphereLight", "Warm", "    float inputs:intensity = 200\n"
                  "    float inputs:radius = 0.15", translate=(0.3, 1.5, 0.0))
    glass = _ball((0.3, 1.5, 0.0), 0.12)
    with_glass = write_stage(stage_dir, FLOOR_VIEW + LOOKS + glass + bulb, name="glass.usda")
    bare = write_stage(stage_dir, FLOOR_VIEW + LOOKS + bulb, name="bare.usda")
    # every pixel's own loop: the glass's outline sends the floor around it to the full loop
    # in one render and not in the other, and the two are compared to 1e-3
    full = ["lighting.shading_rate=full"]
    lit, P, manifest = _render(render_to, with_glass, "64x64", full)
    reference, _, _ = _render(render_to, bare, "64x64", full)
    floor = np.abs(P[..., 1]) < 1e-4
    assert manifest["stats"]["shadows"]["shadowed"] == 1 and floor.mean() > 0.9
    np.testing.assert_allclose(lit[floor], reference[floor], rtol=1e-3)


def test_bench_frame_shadowed_reports_the_maps_against_the_gbuffer(tmp_path):
    """`bench frame --shadowed`: the shadowed bench scene (a sun's 4 cascades, 8 cube maps), every
    frame making its maps, their time over the G-buffer pass's and the domes' share."""
    from helpers.cli import invoke

    out = tmp_path / "bench.json"
    result = invoke("bench", "frame", "--shadowed", "--res", "32x18", "-p", "deferred_basic",
                    "--frames", "1", "--json", out)
    assert result.returncode == 0, result.stdout + result.stderr
    record = json.loads(out.read_text())[0]
    shadows = record["shadows"]
    assert shadows["shadowed"] == 9 and shadows["maps"] == 4 + 8 * 6
    # every light's range holds the camera: the maps keep the scene's sizes (2048, 512)
    assert shadows["texels"] == 4 * 2048**2 + 8 * 6 * 512**2
    assert 0 < shadows["caster_instances"] < shadows["caster_instances_unculled"]
    assert shadows["shadow_ratio"] == pytest.approx(shadows["shadow_maps_ms"] / shadows["gbuffer_ms"])
    assert record["domes"]["dome_ratio"] is not None
    # the lighting's ratio counts the shadow mask it reads (9 lights: two draws of 8 at most)
    lighting, ms = record["lighting"], record["pass_ms"]
    assert lighting["lighting_over_gbuffer"] == pytest.approx(
        (ms["lighting"] + ms["shadow_mask"]) / ms["gbuffer"])
    assert "x the gbuffer pass" in result.stdout
    clash = invoke("bench", "frame", "--shadowed", "--stage", "x.usda")
    assert clash.returncode == 2 and "leave out --stage" in clash.stdout + clash.stderr


def test_cascades_move_in_whole_texels_as_the_camera_moves():
    """Texel snapping (no GL): a camera moved by less than a texel, by more, or turned keeps
    each cascade's size, and its box moves by whole texels in the light's frame, so the
    rasterized shadow edges stay put instead of shimmering."""
    from usdrender.gpu.shadow_plan import ShadowSettings, cascade_maps
    from usdrender.scene.camera import CameraData, projection_matrix, view_matrix
    from usdrender.scene.types import Camera

    def camera(x: float, turn: float) -> CameraData:
        c, s = math.cos(math.radians(turn)), math.sin(math.radians(turn))
        world = np.array([[c, 0, -s, 0], [0, 1, 0, 0], [s, 0, c, 0], [x, 2.0, 10.0, 1.0]])
        cam = Camera("/Cam", world, near=0.1, far=100.0)
        return CameraData(view_matrix(cam), projection_matrix(cam, 16 / 9), world[3, :3], 0.1, 100.0)

    bounds = (np.array([-20.0, 0.0, -40.0]), np.array([20.0, 3.0, 12.0]))
    direction = _sun_travel(40.0, 20.0)
    # a fixed reach: the splits then do not follow the scene's depth as the camera moves
    settings = ShadowSettings(cascade_size=512, max_distance=30.0)
    base = cascade_maps(direction, camera(0.0, 0.0), bounds, settings)
    for x, turn in ((0.003, 0.0), (0.37, 0.0), (0.0, 3.0)):
        moved = cascade_maps(direction, camera(x, turn), bounds, settings)
        for a, b in zip(base, moved, strict=True):
            assert b.texel == a.texel  # the radius only changes in steps
            # translation column over the texel's clip size: the box's centre in texels
            shift = (b.view_projection[:2, 3] - a.view_projection[:2, 3]) * settings.cascade_size / 2
            np.testing.assert_allclose(shift, np.round(shift), atol=1e-6)
    assert len(base) == 4 and base[0].texel < base[-1].texel


def test_a_light_that_starts_casting_mid_range_casts_from_that_frame(render_to, stage_dir):
    """Shadow lookups are compiled in only while a light casts (SHADOWS): a frame range whose
    sun's shadow:enable turns on at frame 2 renders frame 1 unshadowed and frame 2 as a render
    of that time alone (the graph is made again when the scene's features change)."""
    stage = _ball_under_sun(stage_dir, extra_sun="    bool inputs:shadow:enable.timeSamples = "
                                                  "{ 1: 0, 2: 1 }\n")
    out, _ = render_to(stage, frames="1:2", pipeline="deferred_basic", resolution="64x64",
                       overrides=DIFFUSE)
    unshadowed = channels_by_name(out / "lighting.0001.exr", ("R", "G", "B"))
    shadowed = channels_by_name(out / "lighting.0002.exr", ("R", "G", "B"))
    alone, _ = render_to(stage, time=2.0, pipeline="deferred_basic", resolution="64x64",
                         overrides=DIFFUSE)
    np.testing.assert_array_equal(shadowed, channels_by_name(alone / "lighting.exr", ("R", "G", "B")))
    lit_before = unshadowed.min(axis=-1) > 0.5 * unshadowed.max()
    umbra = lit_before & (shadowed.max(axis=-1) < 1e-3 * unshadowed.max())
    assert umbra.sum() > 20  # frame 1 lit these floor pixels; frame 2 shadows them


def test_each_cube_face_draws_only_the_casters_it_sees(render_to, stage_dir):
    """Two boxes on either side of a point-like light, each across the edge between the cube's
    -y and side faces, their shadows too: each shadow is where the rays from the floor to the
    light meet its box (IoU >= 0.9), while the faces draw fewer casters
    than every caster in every face."""
    light = np.array([0.0, 0.8, 0.0])
    boxes = {"East": ((0.3, 0.0, -0.2), (0.5, 0.4, 0.2)), "West": ((-0.5, 0.0, -0.2), (-0.3, 0.4, 0.2))}
    attrs = "    float inputs:intensity = 40000\n    float inputs:radius = 0.002"
    casters = "".join(_box(name, lo, hi) for name, (lo, hi) in boxes.items())
    stage = write_stage(stage_dir, FLOOR_VIEW + LOOKS + casters
                        + light_prim("SphereLight", "Bulb", attrs, translate=light))
    ratio, P, floor, manifest = _ratio(render_to, stage, "160x160",
                                       on=["lighting.shadows.cube_size=1024"])
    stats = manifest["stats"]["shadows"]
    assert stats["maps"] == 6 and 0 < stats["caster_instances"] < stats["caster_instances_unculled"]
    expected = np.zeros(floor.shape, bool)
    for lo, hi in boxes.values():
        expected |= _ray_hits_box(P, light - P, lo, hi)
    rendered = ratio[..., 0] < 0.5
    side = floor & (np.abs(P[..., 0] - light[0]) > light[1])  # floor seen through the side faces
    assert (expected & side).sum() > 100
    iou = (expected & rendered & floor).sum() / ((expected | rendered) & floor).sum()
    assert iou >= 0.9, iou


# -- the shadows pass ----------------------------------------------------------------------------

def test_a_shadows_entry_in_the_pipeline_renders_what_the_shading_passes_key_does(
        render_to, stage_dir, tmp_path):
    """`- shadows: {cascade_size: 256}` listed in a pipeline gives the picture that
    `lighting.shadows.cascade_size: 256` gives, and the pass it lists is the one that runs."""
    stage = _ball_under_sun(stage_dir)
    listed = tmp_path / "listed.yaml"
    listed.write_text("extends: deferred_basic\ninsert_before:\n  lighting:\n"
                      "    - shadows: {cascade_size: 256}\n")
    by_key, _, key_manifest = _render(render_to, stage, "64x64", ["lighting.shadows.cascade_size=256"])
    out, manifest = render_to(stage, pipeline=str(listed), resolution="64x64", overrides=DIFFUSE)
    by_entry = channels_by_name(out / "lighting.exr", ("R", "G", "B"))
    default, _, _ = _render(render_to, stage, "64x64")
    assert np.array_equal(by_entry, by_key) and not np.array_equal(by_entry, default)
    assert manifest["pipeline"]["passes"].count("shadows") == 1
    assert "shadows" in manifest["timings_ms"]["passes"]
    assert manifest["stats"]["shadows"]["maps"] == key_manifest["stats"]["shadows"]["maps"] == 4


def test_shading_passes_with_other_shadow_parameters_get_maps_of_their_own():
    """Added shadows passes: one per distinct `shadows` parameters, before the first pass with
    them, each shading pass wired to its own; one listed in the pipeline serves every pass."""
    from usdrender.passes.base import REGISTRY
    from usdrender.pipeline import Pipeline

    def chain(**transparent_shadows):
        transparent = REGISTRY["transparent"](REGISTRY["transparent"].Params(shadows=transparent_shadows))
        return Pipeline.build([REGISTRY["gbuffer"].example(), REGISTRY["lighting"].example(), transparent])

    from usdrender import log

    log.take_warnings()
    same = chain()
    assert [p.name for p in same.passes] == ["gbuffer", "shadows", "shadow_mask", "dome", "lighting",
                                             "transparent"]
    assert log.take_warnings() == []
    other = chain(budget=2)
    # a second set of maps costs as much again: the user hears why
    assert log.take_warnings() == [
        "pipeline: transparent needs its own shadows pass (budget 2 against 8), which costs as "
        "much again; give transparent the same settings to share one"]
    assert [p.name for p in other.passes] == ["gbuffer", "shadows", "shadow_mask", "dome", "lighting",
                                              "shadows_transparent", "transparent"]
    wired = {n.name: n.inputs.get("shadows") for n in other.validated_wiring.nodes}
    assert wired["lighting"] == "shadows.maps" and wired["transparent"] == "shadows_transparent.maps"
    assert other.pass_named("shadows_transparent").params.budget == 2
    assert other.pass_named("shadows").params.budget == 8
    listed = Pipeline.build([REGISTRY["gbuffer"].example(),
                             REGISTRY["shadows"](REGISTRY["shadows"].Params(budget=1), "sun_maps"),
                             REGISTRY["lighting"].example()])
    assert [p.name for p in listed.passes] == ["gbuffer", "sun_maps", "shadow_mask", "dome", "lighting"]
    assert listed.validated_wiring.nodes[4].inputs["shadows"] == "sun_maps.maps"
    # the lighting's shadow mask resolves the maps the lighting reads
    assert listed.validated_wiring.nodes[2].inputs["shadows"] == "sun_maps.maps"


def _tube_visibility(P: np.ndarray, half_length: float, height: float, balls, n: int = 96) -> np.ndarray:
    """The lit fraction of a thin tube along x at ``height`` (centre above the origin) seen
    from floor points P (..., 3): its points' rays to P tested against the balls ((centre,
    radius) pairs), each weighted by what it gives P (the silhouette's width times its sine to
    the axis, the floor's cosine, over the squared distance)."""
    s = (np.arange(n) + 0.5) / n * 2 - 1
    q = np.stack([s * half_length, np.full(n, height), np.zeros(n)], -1)  # (n, 3)
    d = q - P[..., None, :]  # (..., n, 3)
    d2 = (d * d).sum(-1)
    dist = np.sqrt(d2)
    sin_axis = np.sqrt(np.maximum(1 - (d[..., 0] / dist) ** 2, 0))
    weight = sin_axis * (d[..., 1] / dist) / d2
    miss = np.ones(d2.shape, bool)
    for ball, radius in balls:
        # the segment P -> q meets the ball where its nearest point to the centre lies within it
        c = np.asarray(ball, float) - P[..., None, :]
        t = np.clip((c * d).sum(-1) / d2, 0, 1)
        miss &= ((c - d * t[..., None]) ** 2).sum(-1) > radius * radius
    return (weight * miss).sum(-1) / weight.sum(-1)


def _split_floor() -> str:
    """The floor in two halves: z < 0 opaque (/Looks/Floor), z > 0 half transparent
    (/Looks/Glass), so that the forward pipeline shades the one with its forward pass and the
    other with its transparent pass; deferred_basic, which has no transparent pass, draws both
    opaque."""
    looks = ('def Scope "Looks" {' + preview_material("Floor", diffuseColor="(0.5, 0.5, 0.5)")
             + preview_material("Glass", diffuseColor="(0.5, 0.5, 0.5)", opacity="0.5") + "}\n")
    half = FLOOR_VIEW[FLOOR_VIEW.index('def Mesh "Floor"'):]
    far = half.replace("(-4, 0, 4), (4, 0, 4)", "(-4, 0, 0), (4, 0, 0)")
    near = (half.replace('"Floor"', '"GlassFloor"').replace("</Looks/Floor>", "</Looks/Glass>")
            .replace("(4, 0, -4), (-4, 0, -4)", "(4, 0, 0), (-4, 0, 0)"))
    return looks + far + near


def test_cylinder_light_shadow_matches_a_ray_cast_penumbra(render_to, stage_dir):
    """A 1.6 m CylinderLight along x, 2 m over the floor, a small ball off its middle and a big
    one beside it (as in tools/cycles_scenes/cylinder.usda): the floor's lit fraction against
    the tube's visible share from each point (ray-cast in numpy). The tube casts short, soft
    shadows, not the dark discs a point at its centre would cast 2 x further out, and the big
    ball's has a dark core, where it hides all of the tube. Every program that filters the
    maps must back-project the tube's casters (passes/common/shadow_defines.py): the shadow
    mask (the lighting at quality fast), the shadow AOV, the light loop (shadow_mask: none),
    and the forward pipeline's forward and transparent passes (one half of the floor each)."""
    half, height = 0.8, 2.0
    balls = [((0.55, 1.0, 0.15), 0.2), ((0.0, 0.9, -0.7), 0.35)]
    attrs = (f"    float inputs:intensity = 30\n    float inputs:radius = 0.03\n"
             f"    float inputs:length = {2 * half}")
    camera = square_camera("(0, 6, -0.9)", -90)
    big = _ball(*balls[1]).replace('"Ball"', '"Big"')
    stage = write_stage(stage_dir, camera + _split_floor() + _ball(*balls[0]) + big
                        + light_prim("CylinderLight", "Tube", attrs, translate=(0, height, 0)))
    # at full shading rate: one lighting program a render (the half rate's estimate takes four)
    full_rate = "lighting.shading_rate=full"
    out, _ = render_to(stage, pipeline="deferred_basic", resolution="64x64",
                       overrides=[*DIFFUSE, "aovs=[lighting, shadow, position]", full_rate])
    masked = channels_by_name(out / "lighting.exr", ("R", "G", "B"))
    aov = channels_by_name(out / "shadow.exr", ("Y",))[..., 0]
    P = channels_by_name(out / "position.exr", ("P.x", "P.y", "P.z"))
    plain, _, _ = _render(render_to, stage, "64x64", [*OFF, full_rate])
    looped, _, _ = _render(render_to, stage, "64x64", ["lighting.shadow_mask=none", full_rate])
    forward_out, _ = render_to(stage, pipeline="forward", resolution="64x64", overrides=[
        f"{shading}.{key}" for shading in ("forward", "transparent") for key in
        ("shading_model=blinn_phong", "specular_strength=0", "cutoff=1e-6")] + ["aovs=[transparent]"])
    forward = channels_by_name(forward_out / "transparent.exr", ("R", "G", "B"))
    # the transparent half is blended premultiplied over black: half its light
    forward = np.where((P[..., 2] > 0)[..., None], 2.0 * forward, forward)

    floor = (np.abs(P[..., 1]) < 1e-4) & (plain.max(axis=-1) > 1e-6)
    shadows = floor.copy()
    for (x, _, z), radius in balls:
        shadows &= np.hypot(P[..., 0] - x, P[..., 2] - z) > radius + 0.05
    # the forward pipeline's halves meet at z = 0, where a pixel may show either
    shadows &= np.abs(P[..., 2]) > 0.1
    for side in (P[..., 2] > 0, P[..., 2] < 0):  # shadows on both
        assert (_tube_visibility(P[shadows & side], half, height, balls) < 0.9).sum() > 20
    expected = _tube_visibility(P[shadows], half, height, balls)
    core = expected < 0.1
    assert core.sum() > 20 and (expected < 0.98).mean() > 0.05
    unshadowed = np.maximum(plain[..., 0][shadows], 1e-30)
    loop = looped[..., 0][shadows] / unshadowed
    for name, lit in (("mask", masked[..., 0][shadows] / unshadowed), ("aov", aov[shadows]), ("loop", loop)):
        err = np.abs(lit - expected)
        # measured: mean 0.022, 95th percentile 0.073, the core 0.023 lit (the mask, the AOV
        # and the loop alike). Without TUBE_SHADOWS in one program (PCSS over the tube as
        # over a sphere light): that one's mean 0.12, 95th percentile 0.37
        assert err.mean() < 0.035 and np.percentile(err, 95) < 0.18, (name, err.mean())
        assert lit[core].mean() < 0.1, (name, lit[core].mean())
    # forward and transparent against the light loop, each on its half of the floor
    forward = forward[..., 0][shadows] / unshadowed
    for name, side in (("forward", P[..., 2][shadows] < 0), ("transparent", P[..., 2][shadows] > 0)):
        err = np.abs(forward[side] - loop[side])
        # measured: mean 0.0003 and 0.0002, 99th percentile 0.010 and 0.008 (interpolated
        # positions against the depth's); 0.09-0.10 mean without the tube's define
        assert err.mean() < 0.005 and np.percentile(err, 99) < 0.03, (name, err.mean())


def _rect_visibility(P: np.ndarray, centre, half: float, ball, radius: float, n: int = 24) -> np.ndarray:
    """The lit fraction of a square RectLight facing down (side 2 ``half``) from floor points P
    (N, 3), ray-cast against the ball, each of its points weighted by its irradiance."""
    s = (np.arange(n) + 0.5) / n * 2 - 1
    q = (np.asarray(centre, float) + np.stack(np.meshgrid(s * half, 0.0, s * half, indexing="ij"), -1)
         .reshape(-1, 3))
    d = q[None] - P[:, None]
    d2 = (d * d).sum(-1)
    weight = (d[..., 1] / np.sqrt(d2)) ** 2 / d2
    c = np.asarray(ball, float)[None, None] - P[:, None]
    t = np.clip((c * d).sum(-1) / d2, 0, 1)
    miss = ((c - d * t[..., None]) ** 2).sum(-1) > radius * radius
    return (weight * miss).sum(-1) / weight.sum(-1)


def test_a_softbox_penumbra_rises_smoothly_as_the_ray_cast_one(render_to, stage_dir):
    """A ball under a 1 m softbox: across its penumbra on the floor the lit fraction follows
    the ray-cast one and rises without steps (the filter's taps used to move with the pixel,
    each a texel wide and several texels apart: bands)."""
    centre, half, ball, radius = (0.0, 2.5, 0.0), 0.5, (0.3, 0.8, 0.0), 0.3
    attrs = (f"    float inputs:intensity = 20\n    float inputs:width = {2 * half}\n"
             f"    float inputs:height = {2 * half}")
    stage = write_stage(stage_dir, FLOOR_VIEW + LOOKS + _ball(ball, radius)
                        + light_prim("RectLight", "Softbox", attrs, translate=centre, rotate=(-90, 0, 0)))
    ratio, P, floor, _ = _ratio(render_to, stage, "96x96")
    row = int(np.argmin(np.abs(P[:, 48, 2])))  # the floor's line through the shadow's middle
    line = floor[row] & (P[row, :, 0] > 0.0)
    got = ratio[row, line, 0]
    expected = _rect_visibility(P[row, line], centre, half, ball, radius)
    assert expected.min() < 0.3 and expected.max() > 0.99
    err = np.abs(got - expected)
    assert err.mean() < 0.07 and err.max() < 0.12, (err.mean(), err.max())  # PCSS's own accuracy
    # the outer penumbra, sized from the blockers' far end (mean + sqrt(3) sigma of their
    # depths): 0.068 darker than the ray cast on average, 0.088 from their mean depth
    outer = (expected > 0.8) & (expected < 0.99)
    assert outer.sum() >= 3 and (got - expected)[outer].mean() > -0.078
    assert np.all(np.diff(got) > -0.01)  # monotonic
    # smooth: its slope changes no faster than the ray-cast one's, give or take 0.02 (the steps
    # of a tap grid that moves with the pixel changed it by 0.06)
    bumps = np.abs(np.diff(got, 2)).max()
    assert bumps < 1.5 * np.abs(np.diff(expected, 2)).max() + 0.02, bumps



def test_the_shadow_mask_gives_the_light_loops_shadows(render_to, stage_dir):
    """quality fast reads each shadowed light's lit fraction from the shadow_mask pass: at full
    resolution the light loop's own lookup (to the mask's half-float precision), at half
    and quarter resolution upsampled where surface and shadow are smooth and looked up
    elsewhere (quarter: twice, through half resolution); all against the shadows filtered in
    the loop (shadow_mask: none)."""
    bulb = light_prim("SphereLight", "Bulb", "    float inputs:intensity = 2000\n"
                      "    float inputs:radius = 0.05", translate=(-0.8, 2.0, 0.3))
    stage = write_stage(stage_dir, FLOOR_VIEW + LOOKS + _ball((0.0, 0.6, 0.0), 0.35)
                        + _sun(55.0, angle=1.0) + bulb)
    images = {}
    for mode in ("none", "full", "half", "quarter"):
        rgb, _, manifest = _render(render_to, stage, "48x48", [f"lighting.shadow_mask={mode}"])
        images[mode] = rgb
        masked = "shadow_mask" in manifest["stats"]
        assert masked == (mode != "none")
    exact = images["none"]
    scale = exact.max()
    assert (exact < 0.2 * scale).sum() > 50  # shadows to compare
    assert np.abs(images["full"] - exact).max() <= 2e-3 * scale
    for mode in ("half", "quarter"):
        error = np.abs(images[mode] - exact).max(axis=-1) / scale
        assert error.mean() < 0.005 and np.percentile(error, 99) < 0.05, (mode, error.mean())


def test_the_shadow_masks_last_odd_row_and_column_are_looked_up_not_copied(render_to, stage_dir):
    """At half resolution (and at quarter, level by level) a texel of the mask between two
    coarser samples mixes them; on the frame's last row and column at an even size (48 pixels:
    pixel 47 lies beyond the last sample, pixel 46) there is none to mix, so it takes its own
    lookup, as at full resolution, and not a copy of its neighbour's sample
    (common/coarse_select.glsl). A plate above the camera, its edge across the frame, under a
    1.5 m softbox high above casts a broad penumbra that changes from each pixel to the next
    along both axes."""
    plate = """
def Mesh "Plate" {
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(-9, 7, 9), (9, 7, -9), (-9, 7, -9)]
    uniform bool doubleSided = 1
}
"""
    softbox = light_prim("RectLight", "Softbox", "    float inputs:intensity = 100\n"
                         "    float inputs:width = 1.5\n    float inputs:height = 1.5",
                         translate=(0.0, 12.0, 0.0), rotate=(-90, 0, 0))
    stage = write_stage(stage_dir, FLOOR_VIEW + LOOKS + plate + softbox)
    # (the light loop's half-rate estimate leaves them to the loop too: lighting_cells.frag)
    images = {mode: _render(render_to, stage, "48x48", [f"lighting.shadow_mask={mode}"])[0][..., 0]
              for mode in ("full", "half")}
    full = images["full"]
    scale = full.max()
    last = (np.s_[:, -1], np.s_[0])  # the last column; the last row (GL's top: the image's first)
    step = np.concatenate([full[:, -1] - full[:, -2], full[0] - full[1]]) / scale
    # a copy of the neighbour's sample would be off by this: measured a median of 0.012
    assert np.median(np.abs(step)) > 0.006, np.median(np.abs(step))
    err = np.abs(images["half"] - full) / scale
    # measured 0 (the same lookup); before, copies: up to 0.032 (0.082 at quarter, whose levels
    # are each upsampled by the same code)
    assert max(err[at].max() for at in last) <= 1e-3


@pytest.mark.gl
def test_a_room_corner_under_its_light_casts_no_line_along_its_joins(render_to, stage_dir):
    """A floor and two walls meeting in a corner, a RectLight near the ceiling and nothing else:
    nothing hides the light from any point, so the lit fraction is 1 everywhere (the shadow
    AOV). The filter read the other wall as a caster: lines 0.89 lit along the joins here
    (0.74 on tools/cycles_scenes/room_corner.usda at 128 x 128)."""
    from helpers.scenes_post import look_at_camera, quad

    floor = quad("Floor", [(-2, 0, -2), (-2, 0, 2), (2, 0, 2), (2, 0, -2)], "Floor")
    back = quad("Back", [(-2, 0, -2), (2, 0, -2), (2, 3, -2), (-2, 3, -2)], "Floor")
    side = quad("Side", [(-2, 0, 2), (-2, 0, -2), (-2, 3, -2), (-2, 3, 2)], "Floor")
    panel = light_prim("RectLight", "Panel", "    float inputs:intensity = 30\n"
                       "    float inputs:width = 1\n    float inputs:height = 1",
                       translate=(0.0, 2.95, -0.3), rotate=(-90, 0, 0))
    stage = write_stage(stage_dir, look_at_camera((1.2, 2.2, 3.6), (-1.2, 1.0, -1.6), aperture=36,
                                                  vertical_aperture=36)
                        + LOOKS + floor + back + side + panel)
    out, _ = render_to(stage, pipeline="deferred_basic", resolution="64x64",
                       overrides=[*DIFFUSE, "aovs=[shadow, normal]"])
    lit = channels_by_name(out / "shadow.exr", ("Y",))[..., 0]
    normal = channels_by_name(out / "normal.exr", ("N.x", "N.y", "N.z"))
    drawn = np.linalg.norm(normal, axis=-1) > 0.5
    assert drawn.sum() > 0.6 * drawn.size
    assert lit[drawn].min() > 0.95, np.sort(lit[drawn])[:5]



@pytest.mark.gl
def test_a_closed_room_under_a_sun_outside_is_dark_inside(render_to, stage_dir):
    """A closed room of single quads (no thickness) with the sun outside it, seen from inside:
    no light reaches any wall, so every pixel that faces the sun is in shadow (the shadow AOV
    0). The bias let the sun in along the joins where another wall hides it: 9 pixels of
    these up to 1.0 lit, bands up to 5 cm wide lit 0.1-0.3 along the joins of
    tools/cycles_scenes/door.usda."""
    from helpers.scenes_post import look_at_camera, quad

    x0, x1, y1 = -2.0, 2.0, 3.0
    walls = [("Floor", [(x0, 0, x0), (x0, 0, x1), (x1, 0, x1), (x1, 0, x0)]),
             ("Ceiling", [(x0, y1, x0), (x1, y1, x0), (x1, y1, x1), (x0, y1, x1)]),
             ("Back", [(x0, 0, x0), (x1, 0, x0), (x1, y1, x0), (x0, y1, x0)]),
             ("Front", [(x1, 0, x1), (x0, 0, x1), (x0, y1, x1), (x1, y1, x1)]),
             ("Left", [(x0, 0, x1), (x0, 0, x0), (x0, y1, x0), (x0, y1, x1)]),
             ("Right", [(x1, 0, x0), (x1, 0, x1), (x1, y1, x1), (x1, y1, x0)])]
    camera = look_at_camera((-1.5, 1.0, 1.5), (2.0, 0.5, -2.0), aperture=36, vertical_aperture=36)
    room = "".join(quad(name, corners, "Floor") for name, corners in walls)
    stage = write_stage(stage_dir, camera + LOOKS + room + _sun(38.0, azimuth=14.0, angle=1.0))
    out, _ = render_to(stage, pipeline="deferred_basic", resolution="48x48",
                       overrides=[*DIFFUSE, "aovs=[shadow, normal]"])
    lit = channels_by_name(out / "shadow.exr", ("Y",))[..., 0]
    normal = channels_by_name(out / "normal.exr", ("N.x", "N.y", "N.z"))
    facing = normal @ -_sun_travel(38.0, 14.0) > 0.05  # walls the sun would light, but for the room
    assert facing.sum() > 0.4 * facing.size
    # measured: 3 pixels of 2,182 above 0 (0.21, 0.13, 0.06), within 5 cm of the ceiling, where
    # the ceiling's edge in the map runs through the texels about the point (not one plane)
    inside = lit[facing]
    assert inside.max() < 0.25 and inside.mean() < 1e-3, (np.count_nonzero(inside), inside.max())
