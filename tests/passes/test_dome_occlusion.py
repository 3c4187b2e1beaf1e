"""The DomeLights' occlusion (docs/lights.md, DomeLight "Occlusion"): the visibility of a
uniform sky from a plane beside a sphere against a numpy hemisphere integral, an unoccluded
plane unchanged, a mirror ball's lower half reflecting the floor's occlusion, and the pass
culled where there is nothing to occlude."""

import json

import numpy as np
import pytest
from helpers.reference import camera_rays, hit_plane_y, hit_sphere, interior
from helpers.stages import ortho_camera, preview_material, square_camera, write_stage

from usdrender.output.images import channels_by_name, write_exr
from usdrender.passes.base import SceneFeatures
from usdrender.scene.dome_directions import (
    REC709_LUMA,
    direction_colours,
    direction_solid_angles,
    dome_directions,
    fibonacci_sphere,
    reduced_radiance,
)

RGB = ("R", "G", "B")
LAMBERT = ["lighting.shading_model=blinn_phong", "lighting.specular_strength=0"]
OCCLUSION_ON = ["lighting.dome_occlusion.enable=true"]
DIRECTIONS = 32  # the default
SKY = 'def DomeLight "Sky" {\n}\n'  # untextured: a uniform white sky, L = 1
SKY_BLUE, GROUND_BEIGE = (0.2, 0.4, 1.0), (1.0, 0.8, 0.5)  # a two-coloured sky's halves
RADIUS = 1.0
GREY = {"diffuseColor": "(0.5, 0.5, 0.5)"}
APERTURE = 8.0  # the orthographic view's side, units (USD gives it in tenths of a unit)
FLOOR = '''
def Mesh "Floor" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-30, -30, 0), (30, -30, 0), (30, 30, 0), (-30, 30, 0)]
    rel material:binding = </Looks/Grey>
}
'''
BALL = '''
def Sphere "Ball" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
    double radius = {radius}
    double3 xformOp:translate = {centre}
    uniform token[] xformOpOrder = ["xformOp:translate"]
    rel material:binding = </Looks/{material}>
}}
'''


def looks(**materials) -> str:
    return 'def Scope "Looks" {' + "".join(preview_material(n, **i) for n, i in materials.items()) + "}\n"


def render_lighting(render_to, stage, size, overrides, pipeline="deferred_basic"):
    out, manifest = render_to(stage, pipeline=pipeline, resolution=f"{size}x{size}",
                              overrides=overrides)
    assert not manifest["warnings"]
    return channels_by_name(out / "lighting.exr", RGB), out


def visible_fraction(d: np.ndarray, r: float, directions: np.ndarray) -> np.ndarray:
    """Cosine-weighted fraction of the sky seen from points (d, 0, 0) of the plane z = 0 beside
    a sphere of radius r touching it at the origin, over unit ``directions``: (count,) per
    point, the estimator the shading evaluates (Σ V cos / Σ cos over the upper hemisphere)."""
    up = directions[directions[:, 2] > 0.0]
    origin = np.stack([d, np.zeros_like(d), np.zeros_like(d)], axis=-1)[:, None, :]
    t = hit_sphere(origin, np.broadcast_to(up, (len(d), *up.shape)), (0.0, 0.0, r), r)
    cos = up[:, 2]
    return (np.isnan(t) * cos).sum(axis=1) / cos.sum()


def hemisphere_grid(n: int) -> np.ndarray:
    """Directions at the centres of an n x 4n (polar x azimuth) grid of the upper hemisphere
    and each cell's measure sin(theta) (times the constant dtheta dphi)."""
    theta = (np.arange(n) + 0.5) * (np.pi / 2) / n
    phi = (np.arange(4 * n) + 0.5) * (2 * np.pi) / (4 * n)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    d = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=-1).reshape(-1, 3)
    return d, np.sin(t).reshape(-1)


def test_hemisphere_integral_meets_the_closed_form():
    """The numpy integral the render is checked against: the cosine-weighted view factor of a
    sphere touching the plane, seen from distance d of the contact point, is (r / D)^3 with
    D = sqrt(d^2 + r^2) (the sphere lies wholly above the horizon)."""
    d = np.array([1.25, 1.5, 2.0, 3.0])
    grid, sin_t = hemisphere_grid(256)
    origin = np.stack([d, 0 * d, 0 * d], -1)[:, None, :]
    t = hit_sphere(origin, np.broadcast_to(grid, (len(d), *grid.shape)), (0, 0, RADIUS), RADIUS)
    w = grid[:, 2] * sin_t
    integral = (np.isnan(t) * w).sum(axis=1) / w.sum()
    np.testing.assert_allclose(integral, 1.0 - (RADIUS / np.hypot(d, RADIUS)) ** 3, atol=2e-3)


@pytest.mark.gl
def test_plane_beside_a_sphere_sees_the_sky_as_the_hemisphere_integral(render_to, stage_dir):
    size = 64
    stage = write_stage(stage_dir, ortho_camera(10 * APERTURE) + looks(Grey=GREY)
                        + FLOOR + BALL.format(radius=RADIUS, centre=(0, 0, RADIUS), material="Grey") + SKY)
    extra = [*LAMBERT, f"lighting.dome_occlusion.directions={DIRECTIONS}"]
    on, out = render_lighting(render_to, stage, size, [*extra, *OCCLUSION_ON])
    stats = json.loads((out / "render.json").read_text())
    assert stats["stats"]["dome_visibility"]["directions"] == DIRECTIONS
    # unoccluded, a Lambert floor under a uniform dome is albedo x L (test_dome.py's closed form)
    ratio = on[..., 1] / 0.5
    # floor pixels by their distance from the contact point (the view is centred on it)
    centre = (np.arange(size) + 0.5) / size * APERTURE - APERTURE / 2
    x, y = np.meshgrid(centre, -centre)
    distance = np.hypot(x, y)
    rings = np.array([1.3, 1.6, 2.0, 2.6, 3.4])
    truth = 1.0 - (RADIUS / np.hypot(rings, RADIUS)) ** 3
    got = np.array([ratio[np.abs(distance - d) < 0.1].mean() for d in rings])
    # the tolerance: what DIRECTIONS directions can resolve. The same estimator in numpy over
    # the render's own directions, each ring averaged like the pixels, misses the integral by
    # up to `quadrature`; the maps' texels (8 / 64 units of the view over `auto`'s 64) and the
    # half-resolution resolve add a little.
    directions = fibonacci_sphere(DIRECTIONS)
    angles = np.linspace(0.0, 2 * np.pi, 64, endpoint=False)
    estimates = []
    for d in rings:
        turned = [directions @ np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
                  for a in angles]
        estimates.append(np.mean([visible_fraction(np.array([d]), RADIUS, t)[0] for t in turned]))
    quadrature = np.abs(np.array(estimates) - truth).max()
    assert quadrature < 0.03  # 32 directions: about 16 above the plane
    np.testing.assert_allclose(got, truth, atol=quadrature + 0.02)
    # occlusion only darkens, and monotonically less with the distance
    assert np.all(np.diff(got) > 0.0) and ratio.max() <= 1.0 + 1e-3


@pytest.mark.gl
def test_contact_shadow_holds_on_a_floor_that_reaches_the_horizon(render_to, stage_dir):
    """Seen in perspective, a floor reaching the horizon makes what the camera sees tens of
    units across: maps over all of it at ``size: auto`` had texels as wide as the sphere's
    contact shadow (0.4 of its radius at 1.3 radii from the contact, 0.08 at 2.6). A near
    cascade around the solid casters resolves it as the orthographic view above does; the
    far one, read only beyond the ball's reach, draws the floor alone. The sky has two
    colours, a blue one above the horizon and a beige ground below, so the sphere's visible
    fraction differs per channel where the floor hides the ground."""
    size, pitch = 48, -25.0
    floor_y = FLOOR.replace("(-30, -30, 0), (30, -30, 0), (30, 30, 0), (-30, 30, 0)",
                            "(-30, 0, 30), (30, 0, 30), (30, 0, -30), (-30, 0, -30)")
    eye = (0.0, 3.0, 6.0)
    env = np.empty((32, 64, 3), np.float32)
    env[:16], env[16:] = SKY_BLUE, GROUND_BEIGE
    write_exr(stage_dir / "sky.exr", env, RGB, "float")
    sky = 'def DomeLight "Sky" {\n    asset inputs:texture:file = @sky.exr@\n}\n'
    stage = write_stage(stage_dir, square_camera(str(eye), rotate_x=pitch, focal=24)
                        + looks(Grey=GREY) + floor_y
                        + BALL.format(radius=RADIUS, centre=(0, RADIUS, 0), material="Grey") + sky)
    on, out = render_lighting(render_to, stage, size, [*LAMBERT, *OCCLUSION_ON,
                                                       "aovs=[lighting, dome_occlusion]"])
    stats = json.loads((out / "render.json").read_text())["stats"]["dome_visibility"]
    assert stats["size"] == 64 and stats["cascades"] == 2
    # each near map draws the floor and the ball, each far one the flat floor alone
    assert stats["caster_instances"] == 3 * stats["directions"]
    origins, dirs = camera_rays(size, size, 24, 24, 24, eye)
    c, s_ = np.cos(np.radians(pitch)), np.sin(np.radians(pitch))
    dirs = dirs @ np.array([[1, 0, 0], [0, c, s_], [0, -s_, c]])  # USD's rotateX, row vectors
    t_floor = np.where(dirs[..., 1] < 0, -origins[..., 1] / np.minimum(dirs[..., 1], -1e-9), np.nan)
    floor = ~np.isnan(t_floor) & np.isnan(hit_sphere(origins, dirs, (0, RADIUS, 0), RADIUS))
    hit = origins + dirs * np.nan_to_num(t_floor)[..., None]
    distance = np.hypot(hit[..., 0], hit[..., 2])
    rings = np.array([1.3, 1.6, 2.0, 2.6])
    truth = 1.0 - (RADIUS / np.hypot(rings, RADIUS)) ** 3
    # the floor sees the blue sky alone, uniform: albedo x blue unoccluded, as under a white sky
    ratio = on / (0.5 * np.array(SKY_BLUE))
    got = np.array([ratio[floor & (np.abs(distance - d) < 0.15)].mean(axis=0) for d in rings])
    # the orthographic test's tolerance (its quadrature error of 32 directions, under 0.03,
    # plus 0.02); the maps over the whole view saw no contact shadow (0.998 at 1.3 radii)
    np.testing.assert_allclose(got, np.repeat(truth[:, None], 3, axis=1), atol=0.05)
    # the sphere: the floor hides the ground below its horizon (from the sphere's side, 2-30
    # degrees down as the 60-unit floor ends), the sphere, convex, nothing of its own. Against
    # the estimator over the render's own directions and colours (dome_directions): the lower
    # half read 0.16 too open when each direction's depth bias was as large as its farthest
    # tap needed, and the penumbra of a far blocker (the floor, seen near the horizon) opened
    # it further (common/dome_visibility.glsl); the half-resolution resolve's mixing with the
    # floor's pixels is most of what is left there. A luminance-weighted fraction, one for all
    # channels, took the ground away as if it were as blue as the sky.
    t_ball = hit_sphere(origins, dirs, (0, RADIUS, 0), RADIUS)
    ball = interior(~np.isnan(t_ball))
    point = origins + dirs * np.nan_to_num(t_ball)[..., None]
    normal = (point - np.array([0.0, RADIUS, 0.0])) / RADIUS
    radiance = reduced_radiance(env)
    sky_dirs, weights = dome_directions(DIRECTIONS, radiance @ REC709_LUMA)
    red_blue = direction_colours(radiance, sky_dirs)
    colours = np.stack([red_blue[:, 0], (1.0 - red_blue @ REC709_LUMA[[0, 2]]) / REC709_LUMA[1],
                        red_blue[:, 1]], axis=-1) * weights[:, None]
    down = np.minimum(sky_dirs[:, 1], -1e-9)
    reach = -point[..., 1:2] / down  # along each direction below the horizon, to the floor
    floor_hit = np.maximum(np.abs(point[..., 0:1] + reach * sky_dirs[:, 0]),
                           np.abs(point[..., 2:3] + reach * sky_dirs[:, 2]))
    seen = (sky_dirs[:, 1] > 0.0) | (floor_hit > 30.0)
    cos = np.maximum(normal @ sky_dirs.T, 0.0)
    estimate = ((cos * seen) @ colours) / np.maximum(cos @ colours, 1e-9)
    visible = channels_by_name(out / "dome_occlusion.exr", ("diffuse.R", "diffuse.G", "diffuse.B"))
    bands = [ball & (normal[..., 1] > lo) & (normal[..., 1] < lo + 0.3) for lo in (-0.45, -0.15, 0.15)]
    got = np.array([visible[band].mean(axis=0) for band in bands])
    want = np.array([estimate[band].mean(axis=0) for band in bands])
    # red, mostly the ground's, is the most open (0.04-0.07): the directions just below the
    # horizon, each a cone partly above it, are softened open where those just above it stay
    # whole (a lit point's search cannot see a floor below it)
    assert np.all(np.abs(got - want) < np.array([[0.11], [0.07], [0.07]])), (got, want)


@pytest.mark.gl
def test_unoccluded_plane_is_unchanged(render_to, stage_dir):
    stage = write_stage(stage_dir, ortho_camera(10 * APERTURE) + looks(Grey=GREY)
                        + FLOOR + SKY)
    on, _ = render_lighting(render_to, stage, 16, OCCLUSION_ON)
    off, _ = render_lighting(render_to, stage, 16, [])
    np.testing.assert_allclose(on, off, rtol=1e-3)


@pytest.mark.gl
def test_mirror_ball_reflects_the_floor_below_its_horizon(render_to, stage_dir):
    """A mirror ball resting on a floor under a uniform sky: per pixel, its reflection's
    visibility is whether the reflected ray meets the floor (numpy's ray-plane intersection):
    0 where it does, 1 where it leaves for the sky, in the lighting pass at half resolution
    (the default: the ray is marched per pixel there too), per pixel, and in the forward
    pass."""
    size = 48
    floor_y = FLOOR.replace("(-30, -30, 0), (30, -30, 0), (30, 30, 0), (-30, 30, 0)",
                            "(-30, 0, 30), (30, 0, 30), (30, 0, -30), (-30, 0, -30)")
    stage = write_stage(stage_dir, square_camera("(0, 1, 8)") + looks(
        Grey=GREY,
        Mirror={"diffuseColor": "(1, 1, 1)", "metallic": 1, "roughness": 0})
        + floor_y + BALL.format(radius=RADIUS, centre=(0, 1, 0), material="Mirror") + SKY)
    # the floor reaches the horizon: maps over what the camera sees need more texels than a
    # 48-pixel image's automatic 64 for the ball's contact with it
    extra = [f"lighting.dome_occlusion.directions={DIRECTIONS}", "lighting.dome_occlusion.size=256"]
    on, out = render_lighting(render_to, stage, size, [*extra, *OCCLUSION_ON,
                                                       "aovs=[lighting, dome_occlusion]"])
    off, _ = render_lighting(render_to, stage, size, extra)
    origins, dirs = camera_rays(size, size, 50, 24, 24, (0, 1, 8))
    t = hit_sphere(origins, dirs, (0, 1, 0), RADIUS)
    inside = interior(~np.isnan(t), 1)
    P = origins + dirs * np.nan_to_num(t)[..., None]
    N = P - np.array([0, 1, 0])
    R = dirs - 2 * np.sum(dirs * N, -1, keepdims=True) * N
    meets_floor = ~np.isnan(hit_plane_y(P, R))
    # a pixel's reflection spans about two pixels' worth of normals: away from the horizon
    clear = inside & (np.abs(R[..., 1]) > 0.1)
    down, up = clear & meets_floor, clear & ~meets_floor
    assert down.sum() > 100 and up.sum() > 100
    visible = channels_by_name(out / "dome_occlusion.exr", ("specular",))[..., 0]
    # the lobe's kernel is never narrower than the directions' spacing: alone it kept 0.11 of
    # the sky where the reflection meets the floor and took 0.2-0.5 of it just above the
    # horizon; the mirror's own ray decides all of a mirror's visibility
    assert visible[down].max() < 0.02, np.sort(visible[down])[-5:]
    assert visible[up].min() > 0.98, np.sort(visible[up])[:5]
    ratio = on[..., 1] / np.maximum(off[..., 1], 1e-6)
    assert ratio[down].max() < 0.02 and ratio[up].min() > 0.98
    # with the occluders' bounce the reflection below the horizon is the floor's radiance,
    # ρ times the sky it sees beside the ball, 1 − (r/D)³ (the closed form of the hemisphere
    # test above), over the sky's 1
    bounced, _ = render_lighting(render_to, stage, size, [*extra, *OCCLUSION_ON,
                                                          "lighting.dome_occlusion.bounce=true"])
    ratio = bounced[..., 1] / np.maximum(off[..., 1], 1e-6)
    floor_at = P + R * np.nan_to_num(hit_plane_y(P, R))[..., None]
    D = np.linalg.norm(floor_at - np.array([0, 1, 0]), axis=-1)
    expected = 0.5 * (1 - (RADIUS / np.maximum(D, RADIUS)) ** 3)
    error = np.abs(ratio[down] - expected[down])
    assert np.median(error) < 0.04, np.median(error)
    assert ratio[up].min() > 0.98
    forward, _ = render_lighting(render_to, stage, size, ["forward.dome_occlusion.enable=true",
                                                          f"forward.dome_occlusion.directions={DIRECTIONS}",
                                                          "forward.dome_occlusion.size=256"],
                                 pipeline="forward")
    per_pixel, _ = render_lighting(render_to, stage, size, [*extra, *OCCLUSION_ON,
                                                            "lighting.dome_occlusion.resolution=full"])
    for image in (forward, per_pixel):
        ratio = image[..., 1] / np.maximum(off[..., 1], 1e-6)
        assert ratio[down].max() < 0.02 and ratio[up].min() > 0.98
    # the G-buffer's quantized normals move a mirror's reflection of a map's texel edge
    difference = np.abs(forward[inside] - per_pixel[inside])
    assert difference.mean() < 0.01 and np.percentile(difference, 95) < 0.03
    # resolved at half resolution, the ray per pixel: only the kernel's share (none for a
    # mirror) and the diffuse (none for a metal) are upsampled
    difference = np.abs(on[inside] - per_pixel[inside])
    assert difference.mean() < 0.01, difference.mean()
    assert np.percentile(difference, 95) < 0.03, np.percentile(difference, 95)


def test_visibility_pass_offers_maps_only_with_a_dome_and_occlusion_on():
    from usdrender.passes.dome_visibility import DomeVisibilityPass

    on = DomeVisibilityPass(DomeVisibilityPass.Params(enable=True))
    off = DomeVisibilityPass(DomeVisibilityPass.Params(enable=False))
    assert on.reflect(SceneFeatures(domes=True)).outputs
    assert not on.reflect(SceneFeatures(domes=False)).outputs
    assert not off.reflect(SceneFeatures(domes=True)).outputs
    assert on.reflect(None).outputs and off.reflect(None).outputs  # validating: no scene yet


def test_textured_dome_directions_follow_its_luminance():
    """A sky bright in one quarter gets most directions there, and the weights make the sum an
    unbiased estimate: Σ w cos over the directions ≈ the luminance-weighted mean cosine."""
    h, w = 64, 128
    lum = np.full((h, w), 0.1)
    lum[: h // 2, : w // 4] = 10.0  # upper rows (+Y), the left quarter (longitude near +pi)
    d, weights = dome_directions(64, lum)
    assert d.shape == (64, 3) and np.allclose(np.linalg.norm(d, axis=1), 1.0)
    assert np.isclose(weights.mean(), 1.0)
    bright = (d[:, 1] > 0) & (np.arctan2(d[:, 0], d[:, 2]) > 0.5 * np.pi - 1e-9)
    assert bright.sum() > 0.6 * 64
    from usdrender.scene.envmap import latlong_directions, texel_solid_angles

    dirs = latlong_directions(w, h)
    mass = lum * texel_solid_angles(w, h)
    mean_up = (np.maximum(dirs[..., 1], 0) * mass).sum() / mass.sum()
    assert abs((weights * np.maximum(d[:, 1], 0)).mean() - mean_up) < 0.05


def _glowing_box_stage(stage_dir, floor_roughness: float = 0.0, box: str = "(0, 0, 0)",
                       sky_diffuse: float = 0.0):
    """A dielectric floor (mirror-smooth by default) under a sun and a sky (specular only by
    default), and on it a box that shines by its emission (alone, by default: black)."""
    from helpers.scenes_post import SUN, cube, look_at_camera, materials, quad

    sky = f'def DomeLight "Sky" {{\n    float inputs:diffuse = {sky_diffuse}\n}}\n'
    return write_stage(stage_dir, look_at_camera((0.0, 1.2, 5.0), (0, 0.4, 0), focal=30) + SUN + sky
                       + materials(Floor={"diffuseColor": "(0.5, 0.5, 0.5)", "roughness": floor_roughness},
                                   Glow={"diffuseColor": box, "emissiveColor": "(1.5, 0.3, 0.2)",
                                         "roughness": 1.0})
                       + quad("Floor", [(-4, 0, -4), (-4, 0, 4), (4, 0, 4), (4, 0, -4)], "Floor")
                       + cube("Box", (0, 0.6, 0), 1.2, "Glow"))


@pytest.fixture(scope="module")
def ssr_frames():
    """One render session for the SSR tests below: their graphs share its compiled programs."""
    from usdrender.gpu.context import create_context
    from usdrender.session import RenderSession
    from usdrender.timed_frames import TimedFrames

    with RenderSession(create_context()) as session:
        yield TimedFrames(session)


OCCLUDED = {"dome_occlusion": {"enable": True, "bounce": True}}


def ssr_frame(frames, size, lighting: dict, aovs: tuple[str, ...] = (), ssr: dict | None = None,
              again: bool = False) -> dict[str, np.ndarray]:
    """One frame of the G-buffer, lighting (``lighting``: its parameters) and SSR (``ssr``: its
    parameters) on the uploaded stage, and with ``again`` a second SSR instance, ``ssr_again``,
    that evaluates the domes' reflection again (its dome_specular port unwired): each pass's
    HDR output (RGB, top row first), the ssr AOV, and the lighting's dome_specular if allocated."""
    from usdrender.gpu.textures import read_texture
    from usdrender.passes.gbuffer import GBufferPass
    from usdrender.passes.lighting import LightingPass
    from usdrender.passes.ssr import SsrPass
    from usdrender.pipeline import Pipeline

    passes = [GBufferPass(GBufferPass.Params()), LightingPass(LightingPass.Params(**lighting)),
              SsrPass(SsrPass.Params(**(ssr or {})))]
    if again:
        passes.append(SsrPass(SsrPass.Params(**(ssr or {})), "ssr_again"))
        passes[-1].wired = {"dome_specular": None, "source": "lighting"}
    aovs = ["lighting", *(p.name for p in passes[2:]), *aovs]
    graph = frames.graph(Pipeline.build(passes, aovs, "<test>", size), size, aovs, colour=False)
    graph.execute()
    out = {p.name: read_texture(graph.resource(f"{p.name}.out"))[..., :3] for p in passes[1:]}
    out["ssr_aov"] = graph.read_aov("ssr").pixels
    if "lighting.dome_specular" in graph.textures:
        out["dome_specular"] = read_texture(graph.resource("lighting.dome_specular"))[..., :3]
    frames.release(graph)
    return out


@pytest.mark.gl
def test_ssr_takes_away_the_dome_reflection_the_lighting_pass_added(ssr_frames, stage_dir):
    """Where an SSR ray hits, the composite replaces the dome's reflection with the hit's:
    it must take away what the lighting pass added, the occluded reflection. A glossy
    dielectric floor under a sun and a specular-only sky reflects a box that shines by its
    emission alone, so the reflected colour is the same with occlusion on and off, and the
    image after SSR must be too (where occlusion darkened the lighting pass's reflection,
    taking away the unoccluded one darkened it twice)."""
    ssr_frames.load(str(_glowing_box_stage(stage_dir)))
    ssr = {"half_resolution": False, "filter_radius": 0}
    on = ssr_frame(ssr_frames, (64, 48), OCCLUDED, ssr=ssr)
    off = ssr_frame(ssr_frames, (64, 48), {"dome_occlusion": {"enable": False}}, ssr=ssr)
    # the floor's pixels whose rays hit the box, away from the hit mask's edges (its fades)
    hit = (on["ssr_aov"][..., 3] > 0) & (off["ssr_aov"][..., 3] > 0) & (on["ssr_aov"][..., 0] > 0.5)
    hit = interior(hit, 2)
    assert hit.sum() > 15
    dimmed = (off["lighting"] - on["lighting"])[hit].mean()
    assert dimmed > 0.02  # the box hides the sky: the lighting pass reflects less of it
    after = np.abs(on["ssr"] - off["ssr"])[hit]
    assert after.mean() < 0.1 * dimmed and np.percentile(after, 95) < 0.3 * dimmed


@pytest.mark.gl
def test_ssr_reads_the_dome_reflection_the_lighting_pass_wrote(ssr_frames, stage_dir):
    """The lighting pass writes the domes' reflection it added (its ``dome_specular`` output)
    and SSR's composite takes that away where a ray hits, instead of marching the sharp lobe's
    reflection ray again: in one graph, an SSR instance reading it and one evaluating it again
    (the port unwired) give one image, to half-float rounding, for each light loop that writes
    it (the tiled loop at half rate: its estimate and its full loop; the full-screen loop with
    the split AOVs; the light volumes). Without a reader the output is not allocated."""
    # a glossy floor: the sky's reflection around a ray that hits the box is partly hidden (the
    # sharp lobe's ray, the kernel), and the lit box bounces the sky in its place
    ssr_frames.load(str(_glowing_box_stage(stage_dir, floor_roughness=0.2, box="(0.5, 0.5, 0.5)",
                                           sky_diffuse=1.0)))
    size = (48, 36)
    for mode, aovs in (("tiled", ()), ("fullscreen", ("diffuse",)), ("volumes", ())):
        frame = ssr_frame(ssr_frames, size, {"mode": mode, **OCCLUDED}, aovs, again=True)
        read, evaluated, term = frame["ssr"], frame["ssr_again"], frame["dome_specular"]
        # where a ray's hit replaced the sky's reflection, which the lighting pass wrote there
        replaced = np.abs(evaluated - frame["lighting"]).max(axis=-1) > 0.05
        assert replaced.sum() > 20 and (term[replaced].min(axis=-1) > 0.05).sum() > 10, mode
        np.testing.assert_allclose(read, evaluated, rtol=2e-3, atol=2e-3, err_msg=mode)
    # the lighting pass and no SSR: the output is offered, not allocated
    from usdrender.passes.gbuffer import GBufferPass
    from usdrender.passes.lighting import LightingPass
    from usdrender.pipeline import Pipeline

    passes = [GBufferPass(GBufferPass.Params()), LightingPass(LightingPass.Params(**OCCLUDED))]
    lit_only = Pipeline.build(passes, ["lighting"], "<test>", size)
    graph = ssr_frames.graph(lit_only, size, ["lighting"], colour=False)
    assert "lighting.dome_specular" not in graph.textures and graph.resource("lighting.out") is not None
    ssr_frames.release(graph)


def test_map_size_follows_the_image_and_resolved_scales_are_recovered():
    """``size: auto`` is a quarter of the longer side in multiples of 32, within 64 and 256; a
    given size is kept. The scale a resolved texture was made at is found again from its
    width, whatever the frame's width (TextureFormat rounds up)."""
    from usdrender.gpu.dome_visibility import map_size
    from usdrender.passes.dome_visibility import resolved_scale

    sizes = ((32, 32), (64, 48), (480, 270), (960, 540), (1920, 1080))
    assert [map_size("auto", w, h) for w, h in sizes] == [64, 64, 128, 256, 256]
    assert map_size(512, 64, 64) == 512
    for width in (1, 5, 33, 64, 1921):
        for scale in (1, 2, 4):
            low = -(-width // scale)
            assert -(-width // resolved_scale(width, low)) == low


def test_refining_levels_follow_the_frame_size():
    """Coarser passes are made only where they keep MIN_COARSE_TEXELS along the longer side:
    none for the suite's small renders, one at 960 x 540, two at 1080p; none with refine off."""
    from usdrender.passes.dome_occlusion import DomeOcclusionParams as Params
    from usdrender.passes.dome_occlusion import DomeOcclusionPass

    half = DomeOcclusionPass(Params())
    assert [half.levels_for(w, h) for w, h in ((64, 64), (508, 96), (512, 96), (960, 540), (1920, 1080))] \
        == [0, 0, 1, 1, 2]
    assert DomeOcclusionPass(Params(resolution="quarter")).levels_for(1920, 1080) == 1
    assert DomeOcclusionPass(Params(refine=False)).levels_for(1920, 1080) == 0


@pytest.mark.gl
def test_refined_resolve_meets_the_half_resolution_one(render_to, stage_dir):
    """Resolved at quarter resolution and refined at half only where the quarter texels
    disagree (512 pixels wide: one coarser pass), a mirror ball on a floor (its contact shadow,
    its reflection's horizon, its silhouette) meets the half-resolution resolve; the quarter
    resolution alone, which the refinement starts from, misses it by more."""
    floor_y = FLOOR.replace("(-30, -30, 0), (30, -30, 0), (30, 30, 0), (-30, 30, 0)",
                            "(-30, 0, 30), (30, 0, 30), (30, 0, -30), (-30, 0, -30)")
    stage = write_stage(stage_dir, square_camera("(0, 1.2, 5)", rotate_x=-8) + looks(
        Grey=GREY, Mirror={"diffuseColor": "(1, 1, 1)", "metallic": 1, "roughness": 0})
        + floor_y + BALL.format(radius=RADIUS, centre=(0, 1, 0), material="Mirror") + SKY)
    common = [*OCCLUSION_ON, "lighting.dome_occlusion.size=128"]

    def render(*extra):
        out, manifest = render_to(stage, pipeline="deferred_basic", resolution="512x64",
                                  overrides=[*common, *extra])
        assert not manifest["warnings"]
        return channels_by_name(out / "lighting.exr", RGB)

    half = render("lighting.dome_occlusion.refine=false")
    refined = render()
    quarter = render("lighting.dome_occlusion.refine=false", "lighting.dome_occlusion.resolution=quarter")
    scale = np.maximum(half, 0.05)
    refined_error = np.abs(refined - half) / scale
    quarter_error = np.abs(quarter - half) / scale
    # here 0.0003 and 0.010, against the quarter resolution's 0.029 and 0.71
    assert refined_error.mean() < 0.005, refined_error.mean()
    assert np.percentile(refined_error, 99) < 0.05, np.percentile(refined_error, 99)
    assert np.percentile(refined_error, 99) < 0.25 * np.percentile(quarter_error, 99)


def test_direction_shares_integrate_the_sphere_also_where_the_sky_is_black():
    """Each direction's share of the sphere times the sky's luminance there is its weight, and
    the shares sum a plain integral (what the occluders' radiance is summed with) where the
    sky is black too: ∫ 1 = 4π, ∫ max(0, y) = π, in the weights' units (they sum to the count
    of directions where the luminance's integral is ∫ L)."""
    from usdrender.scene.envmap import texel_solid_angles

    h, w = 64, 128
    lum = np.full((h, w), 1.0)
    lum[h // 2:] = 0.0  # a black ground
    lum[: h // 4, : w // 4] = 20.0
    d, weights = dome_directions(DIRECTIONS, lum)
    shares = direction_solid_angles(DIRECTIONS, lum, 0.0)
    np.testing.assert_allclose(shares * reduced_luminance_at(lum, d), weights, rtol=1e-9)
    units = DIRECTIONS / (lum * texel_solid_angles(w, h)).sum()
    # the uniform quarter alone covers the ground: a coarse estimate, but not 0
    ground = shares[d[:, 1] < 0].sum() / units
    assert 0.5 * 2 * np.pi < ground < 1.5 * 2 * np.pi
    assert abs(shares.sum() / units / (4 * np.pi) - 1) < 0.2
    assert abs((shares * np.maximum(d[:, 1], 0)).sum() / units / np.pi - 1) < 0.2
    constant = direction_solid_angles(DIRECTIONS, None, 2.0)
    np.testing.assert_allclose(constant * 2.0, dome_directions(DIRECTIONS, None)[1])


def reduced_luminance_at(lum: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The luminance texel at each direction (unfiltered, as the directions were sampled)."""
    from usdrender.scene.envmap import direction_to_latlong

    u, v = direction_to_latlong(d)
    h, w = lum.shape
    return lum[np.clip((v * h).astype(int), 0, h - 1), np.clip((u * w).astype(int), 0, w - 1)]


@pytest.mark.gl
def test_a_floor_bounces_the_sky_it_hides_onto_a_sphere_above_it(render_to, stage_dir):
    """A sphere floating over a coloured floor under a uniform white dome (L = 1), with the
    occluders' bounce: where the floor hides the sky, its radiance ρ (ρ E / π, E = π) takes the
    sky's place, so the diffuse visibility at a normal n is the sky's share (1 + n_y) / 2 plus
    ρ times the floor's (1 − n_y) / 2 (per channel: ρ is the floor's colour), within the 32
    directions' own quadrature error, as numpy evaluates it with the same directions. Without
    the bounce it is the sky's share alone. The floor reaches far enough to stand for an
    infinite plane (at 60 m the sky past its edge opened the underside by 0.09)."""
    size, albedo = 48, np.array([0.8, 0.4, 0.2])
    floor_y = FLOOR.replace("(-30, -30, 0), (30, -30, 0), (30, 30, 0), (-30, 30, 0)",
                            "(-300, 0, 300), (300, 0, 300), (300, 0, -300), (-300, 0, -300)")
    stage = write_stage(stage_dir, square_camera("(0, 5, 10)") + looks(
        Grey={"diffuseColor": "(0.8, 0.4, 0.2)"}, Ball=GREY)
        + floor_y + BALL.format(radius=RADIUS, centre=(0, 5, 0), material="Ball") + SKY)
    on = [*OCCLUSION_ON, "aovs=[lighting, dome_occlusion]"]
    visibility = {}
    for bounce in (True, False):
        _, out = render_lighting(render_to, stage, size, [*on, f"lighting.dome_occlusion.bounce={bounce}"])
        visibility[bounce] = channels_by_name(out / "dome_occlusion.exr",
                                              ("diffuse.R", "diffuse.G", "diffuse.B"))
    origins, dirs = camera_rays(size, size, 50, 24, 24, (0, 5, 10))
    t = hit_sphere(origins, dirs, (0, 5, 0), RADIUS)
    inside = interior(~np.isnan(t), 1)
    n = (origins + dirs * np.nan_to_num(t)[..., None] - np.array([0, 5, 0]))[inside]
    sky_share = (1 + n[:, 1:2]) / 2
    expected = sky_share + albedo * (1 - n[:, 1:2]) / 2
    # the same estimate over the 32 uniform directions (an untextured dome), per point
    d = fibonacci_sphere(DIRECTIONS)
    cos = np.maximum(n @ d.T, 0.0)
    up = (d[:, 1] > 0).astype(float)
    quadrature = (cos * up).sum(axis=1, keepdims=True) / cos.sum(axis=1, keepdims=True)
    quadrature = quadrature + albedo * (1 - quadrature)
    tolerance = np.abs(quadrature - expected).max(axis=0) + 0.03
    error = np.abs(visibility[True][inside] - expected)
    assert np.all(error.mean(axis=0) < tolerance), (error.mean(axis=0), tolerance)
    # the underside sees the floor's colour: red over blue as the floor's
    under = n[:, 1] < -0.5
    assert under.sum() > 10
    bounced = visibility[True][inside][under] - visibility[False][inside][under]
    np.testing.assert_allclose(bounced.mean(axis=0) / bounced.mean(axis=0)[0], albedo / albedo[0], atol=0.05)
    error = np.abs(visibility[False][inside] - sky_share)
    assert np.all(error.mean(axis=0) < 0.04), error.mean(axis=0)
