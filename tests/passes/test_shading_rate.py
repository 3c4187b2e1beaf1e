"""The light loop at half rate (docs/lights.md, "Shading rate"): against the full loop on a
smooth lit floor within the estimate's bound, and a highlight and a silhouette left to the
full loop, bit for bit."""

import numpy as np
import pytest
from helpers.stages import FLOOR_VIEW, light_prim, preview_material, write_stage

pytestmark = pytest.mark.gl

SIZE = 64
LIGHT_ERROR = 1.0 / 128.0  # shaders/lighting_cells.frag: the estimate's error, relative
HALF_FLOAT = 2.0 ** -10    # the parts and the output are half floats (2^-11 relative each)
SUBNORMAL = 2.0 ** -23     # and two of their subnormals' steps near 0


def _stage(folder, ball: bool):
    """The floor seen from above under a small sphere light, and with ``ball`` a glossy ball on
    it, whose highlight is a few pixels wide."""
    looks = 'def Scope "Looks" {' + preview_material("Floor", diffuseColor="(0.5, 0.5, 0.5)") \
        + preview_material("Glossy", diffuseColor="(0.1, 0.2, 0.6)", roughness=0.05) + "}\n"
    body = FLOOR_VIEW + looks + light_prim("SphereLight", "Bulb", "    float inputs:intensity = 3000\n"
                                           "    float inputs:radius = 0.02", (0.4, 1.5, -0.3))
    if ball:
        body += '''
def Sphere "Ball" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    double radius = 0.6
    double3 xformOp:translate = (-0.2, 0.6, 0.1)
    uniform token[] xformOpOrder = ["xformOp:translate"]
    rel material:binding = </Looks/Glossy>
}
'''
    return write_stage(folder, body)


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """Per stage (floor, ball): the lighting at full rate, at half rate, and which pixels took
    the half-rate estimate."""
    from usdrender.bench.lights import LightingRig
    from usdrender.gpu.context import create_context
    from usdrender.gpu.textures import read_texture
    from usdrender.session import RenderSession
    from usdrender.timed_frames import TimedFrames

    ctx = create_context()
    made = {}
    for ball in (False, True):
        folder = tmp_path_factory.mktemp(f"ball_{ball}")
        with RenderSession(ctx) as session:
            scene = TimedFrames(session).open(str(_stage(folder, ball)))
        rig = LightingRig(ctx, scene, SIZE, SIZE)
        full = rig.image("tiled", shading_rate="full")[..., :3]
        graph = rig.graph("tiled", shading_rate="half")
        graph.execute()
        half = graph.read_aov("lighting").pixels[..., :3]
        depth = np.asarray(read_texture(graph.private[("lighting", "light_estimated")]))
        estimated = depth.reshape(SIZE, SIZE, -1)[..., 0] < 1.0  # rows as the AOV's
        rig.release_graph(graph)
        rig.release()
        made[ball] = full, half, estimated
    ctx.release()
    return made


def _within_bound(full, half, estimated):
    err = np.abs(half - full).max(axis=-1)
    bound = (LIGHT_ERROR + HALF_FLOAT) * full.max(axis=-1) + SUBNORMAL
    assert np.all(err[estimated] <= bound[estimated])
    # the full loop's pixels are its own, bit for bit
    assert np.array_equal(half[~estimated], full[~estimated])


def test_a_smooth_lit_floor_takes_the_estimate_within_its_bound(rendered):
    full, half, estimated = rendered[False]
    assert estimated.mean() > 0.95  # nearly every pixel: the light is a smooth ramp there
    assert not np.array_equal(half, full)  # and it is the estimate, not the full loop
    _within_bound(full, half, estimated)


def test_a_highlight_and_a_silhouette_are_shaded_by_the_full_loop(rendered):
    full, half, estimated = rendered[True]
    _within_bound(full, half, estimated)
    luminance = full.mean(axis=-1)
    y, x = np.unravel_index(np.argmax(luminance), luminance.shape)
    around = luminance[y - 3:y + 4, x - 3:x + 4]
    assert around.min() < 0.5 * luminance[y, x]  # a highlight a few pixels wide
    # every pixel of it but the samples' own (even in x and y, in GL's bottom-up rows) is the loop's
    rows, cols = np.mgrid[y - 1:y + 2, x - 1:x + 2]
    own_sample = (cols % 2 == 0) & ((SIZE - 1 - rows) % 2 == 0)
    assert not estimated[rows, cols][~own_sample].any()
    # the ball's outline against the floor: pixels whose neighbours lie on the other surface
    ball = full[..., 2] > 1.5 * full[..., 0]  # the blue glaze against the grey floor
    edge = ball ^ np.roll(ball, 1, axis=1) | ball ^ np.roll(ball, 1, axis=0)
    edge[0, :] = edge[:, 0] = False
    odd = ~((np.arange(SIZE)[None, :] % 2 == 0) & ((SIZE - 1 - np.arange(SIZE)[:, None]) % 2 == 0))
    assert edge.sum() > 40
    assert not estimated[edge & odd].any()


def test_reference_quality_volumes_and_split_aovs_shade_every_pixel():
    """Half rate is quality fast's, in the modes that loop per pixel, without the lobe and
    light-group AOVs (summed per pixel); the others keep the full loop and its textures."""
    from usdrender.passes.lighting import LightingPass, half_rate
    from usdrender.scene.features import SceneFeatures

    def rate_textures(**params) -> bool:
        return "light_diffuse" in LightingPass(LightingPass.Params(**params)).reflect(None).internal

    assert rate_textures() and rate_textures(mode="fullscreen") and rate_textures(mode="clustered")
    assert not rate_textures(quality="reference")
    assert not rate_textures(mode="volumes")
    assert not rate_textures(shading_rate="full")
    assert half_rate(LightingPass.Params(), SceneFeatures())
    assert not half_rate(LightingPass.Params(), SceneFeatures(aovs=frozenset({"diffuse"})))
