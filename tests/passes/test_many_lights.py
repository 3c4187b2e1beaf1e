"""Many lights: every lighting mode against the fullscreen loop, the light range against its
closed form, the GPU light lists against a brute-force count, bad lights, the bench scene."""

import math

import numpy as np
import pytest
from helpers.cli import invoke
from helpers.stages import floor_stage

from usdrender.output.images import channels_by_name
from usdrender.scene.lights import light_extent, light_range, range_window
from usdrender.scene.types import DISK, DISTANT, RECT, LightSet

pytestmark = pytest.mark.gl

SIZE = (128, 72)
CULLED = ("volumes", "tiled", "clustered")


@pytest.fixture(scope="module")
def ctx():
    from usdrender.gpu.context import create_context

    context = create_context()
    yield context
    context.release()


@pytest.fixture(scope="module")
def fullscreen_of(ctx):
    """fullscreen_of(count, seed, size): the fullscreen image of light_field(count, seed) at
    size, made once per module (several tests compare their modes with the same one)."""
    from usdrender.bench.lights import LightingRig
    from usdrender.bench.many_lights import light_field

    made = {}

    def get(count: int, seed: int, size: tuple[int, int]) -> np.ndarray:
        if (count, seed, size) not in made:
            rig = LightingRig(ctx, light_field(count, seed=seed), *size)
            made[count, seed, size] = rig.image("fullscreen")
            rig.release()
        return made[count, seed, size]

    return get


def _with_camera_light(scene) -> LightSet:
    """Add a bright sphere light whose range holds the camera, and a dim distant light."""
    eye = scene.camera.world[3, :3]
    lights = scene.lights
    extra = LightSet(["/Lights/AroundCamera", "/Lights/Moon"], np.array([1, DISTANT], np.int32),
                     np.array([[1.0, 0.9, 0.8], [0.3, 0.4, 0.6]]), np.array([2.0, 0.05]),
                     np.array([eye + [0.5, -3.0, -2.0], [0, 0, 0]]),
                     np.array([[0, 0, -1.0], [0.3, -1.0, 0.2]]), np.array([0.1, 0.0]))
    return LightSet(lights.paths + extra.paths, *(np.concatenate([getattr(lights, f), getattr(extra, f)])
                                                  for f in ("kind", "color", "radiant", "position",
                                                            "direction", "radius")))


@pytest.fixture(scope="module", params=[1, 100, 1000])
def field(request, ctx):
    from usdrender.bench.lights import LightingRig
    from usdrender.bench.many_lights import light_field

    # with 100 lights, the 8 most important cast shadows (cube maps): every mode reads them
    scene = light_field(request.param, seed=7, shadows=request.param == 100)
    if request.param == 100:
        scene.lights = _with_camera_light(scene)
        from usdrender.scene.lights import DEFAULT_CUTOFF
        r = light_range(scene.lights.color[-2:-1] * scene.lights.radiant[-2:-1, None], DEFAULT_CUTOFF)
        assert np.linalg.norm(scene.lights.position[-2] - scene.camera.world[3, :3]) < r[0]
    rig = LightingRig(ctx, scene, *SIZE)
    reference = rig.image("fullscreen")
    yield request.param, rig, reference, scene
    rig.release()


@pytest.mark.parametrize("mode", ["forward", *CULLED])
def test_mode_matches_fullscreen(ctx, field, mode):
    from usdrender.bench.lights import LightingRig

    count, rig, reference, scene = field
    peak = reference[..., :3].max()
    lit = (reference[..., :3].max(axis=-1) > 1e-3 * peak).sum()
    assert peak > 0 and lit >= (5 if count == 1 else 0.2 * reference[..., 0].size)
    assert (reference[..., 3] > 0).mean() > 0.5
    forward = mode == "forward" and count > 1
    if forward:
        # forward shades every fragment with every light: at a quarter of the pixels; it
        # filters the shadows in its light loop, against the lighting doing the same (every
        # lighting mode reads the same shadow mask)
        rig = LightingRig(ctx, scene, SIZE[0] // 2, SIZE[1] // 2)
        reference = rig.image("fullscreen", **({"shadow_mask": "none"} if count == 100 else {}))
    got = rig.image(mode)
    if count == 100:
        assert rig.stats["shadows"]["shadowed"] == 8
    else:  # no light casts: the shadows pass is culled
        assert "shadows" not in rig.stats
    keep = _away_from_bulbs(rig) if mode == "forward" else np.ones(got.shape[:2], bool)
    assert keep.mean() > 0.995  # the pixels a bulb touches: a few, more of a quarter-size image
    assert np.abs(got - reference)[keep].max() < 1e-3 * peak
    if mode in ("tiled", "clustered") and count == 1000:
        entries, cells = rig.stats["light_list_entries"], math.prod(rig.size) / 16**2
        assert 0 < entries < 0.2 * cells * count  # the lists cull: far from every light everywhere
    if forward:
        rig.release()


def _away_from_bulbs(rig) -> np.ndarray:
    """Pixels whose surface is not within 1 % of a sphere light's radius of its surface. Where
    a bulb touches a surface the sphere fills nearly half the directions and the irradiance
    turns on the last bits of the position, which forward and deferred shading rebuild
    differently (one pixel of the field at 1,000 lights: a bulb 24 um off a ball)."""
    graph = rig.graph("fullscreen")
    graph.execute()
    position = graph.read_aov("position").pixels  # world P from the G-buffer's depth
    rig.release_graph(graph)
    P = position.reshape(-1, 3)
    lights = rig.gpu.scene.lights
    spheres = lights.kind == 1
    gap = np.full(len(P), np.inf)
    for c, r in zip(lights.position[spheres], lights.radius[spheres], strict=True):
        gap = np.minimum(gap, (np.linalg.norm(P - c, axis=1) - r) / r)
    return (gap > 0.01).reshape(position.shape[:2])


AREA_KINDS = ("sphere", "rect", "disk", "cylinder")


@pytest.fixture(scope="module")
def area_field(ctx):
    """300 lights of every area kind, tilted and turned (bench/many_lights.py)."""
    from usdrender.bench.lights import LightingRig
    from usdrender.bench.many_lights import light_field

    scene = light_field(300, seed=9, kinds=AREA_KINDS, shadows=True)  # the budget's 8 cast
    assert set(scene.lights.kind.tolist()) == {1, 2, 3, 4}
    rig = LightingRig(ctx, scene, *SIZE)
    yield rig, rig.image("fullscreen"), scene
    rig.release()


@pytest.mark.parametrize("mode", ["forward", *CULLED])
def test_mode_matches_fullscreen_with_every_area_light_kind(ctx, area_field, mode):
    """Rect, disk, cylinder and sphere lights: every culled mode and the forward pass give the
    fullscreen image (deferred = forward), so the culling bounds hold their shapes."""
    from usdrender.bench.lights import LightingRig
    from usdrender.bench.many_lights import light_field

    rig, reference, scene = area_field
    peak = reference[..., :3].max()
    assert peak > 0 and (reference[..., :3].max(axis=-1) > 1e-3 * peak).mean() > 0.2
    if mode == "forward":
        # forward shades every fragment with every light, so 60 of every kind at a quarter of
        # the pixels (all 300 took a third of the suite's slowest test); it filters the shadows
        # in its light loop: against the lighting doing the same (every lighting mode reads the
        # same shadow mask)
        scene = light_field(60, seed=9, kinds=AREA_KINDS, shadows=True)
        assert set(scene.lights.kind.tolist()) == {1, 2, 3, 4}
        rig = LightingRig(ctx, scene, SIZE[0] // 2, SIZE[1] // 2)
        reference = rig.image("fullscreen", shadow_mask="none")
        peak = reference[..., :3].max()
    got = rig.image(mode)
    assert rig.stats["shadows"]["shadowed"] == 8 and rig.stats["shadows"]["maps"] > 8
    keep = _away_from_bulbs(rig) if mode == "forward" else np.ones(got.shape[:2], bool)
    assert keep.mean() > 0.995  # the pixels a bulb touches: a few, more of a quarter-size image
    assert np.abs(got - reference)[keep].max() < 1e-3 * peak
    if mode == "forward":
        rig.release()


@pytest.mark.parametrize("refined", [False, True])
def test_light_lists_count_every_light_that_reaches(ctx, refined):
    """Lights per pixel from the tiled lists equal a brute-force count over all lights from the
    G-buffer positions (rects and disks only on their lit side); those from the 4 x 4 block
    lists equal the count of lights that reach the pixel and lie in front of its tangent plane
    (n.l > 0). No list misses a light that lights a pixel."""
    from usdrender.bench.lights import LightingRig, lights_per_pixel
    from usdrender.bench.many_lights import light_field
    from usdrender.gpu.textures import read_texture
    from usdrender.passes.gbuffer import unpack_normal_material, world_positions
    from usdrender.scene.lights import DEFAULT_CUTOFF

    scene = light_field(300, seed=3, kinds=AREA_KINDS if refined else ("sphere",))
    rig = LightingRig(ctx, scene, *SIZE)
    graph = rig.graph("tiled")
    graph.execute()
    grid = graph.passes[-1].grid
    assert grid.refined
    counted = lights_per_pixel(rig, graph, refined)
    # the blocks' lists, each read by a sixteenth of a tile's pixels, hold fewer lights
    assert grid.shaded_entries() < 0.5 * 16 * grid.pairs
    depth = read_texture(graph.textures["gbuffer.depth"])
    covered = depth[..., 0] > 0
    P = world_positions(depth, np.linalg.inv(rig.camera.view_projection))[covered]
    N = unpack_normal_material(read_texture(graph.textures["gbuffer.normal_material"]))[0][covered]
    lights = scene.lights
    extent = light_extent(lights)  # area lights: their shape reaches this far past the centre
    r2 = (light_range(lights.color * lights.radiant[:, None], DEFAULT_CUTOFF) + extent) ** 2
    to_light = lights.position[None] - P[:, None, :]
    lit = (to_light * to_light).sum(-1) < r2[None]
    # rects and disks light only the side their direction points to
    one_sided = np.isin(lights.kind, (RECT, DISK))
    lit &= ~one_sided[None] | ((-to_light * lights.direction[None]).sum(-1) > 0)
    facing = (to_light * N[:, None, :]).sum(-1) > -extent[None]
    brute = (lit & facing if refined else lit).sum(1)
    assert brute.mean() > 1.0 and (lit & ~facing).sum() > 0.1 * lit.sum()
    # pixel by pixel; allow the rare light exactly at the range edge or in the tangent plane
    assert np.abs(counted - brute).max() <= 1
    assert (counted != brute).mean() < 0.01
    rig.release_graph(graph)
    rig.release()


def test_block_lists_drop_lights_behind_the_surface_only_where_every_term_has_n_dot_l(ctx):
    """UsdPreviewSurface's block lists leave out lights behind every pixel of a block; the
    seed's blinn_phong, whose specular term lacks n.l, keeps them and still matches the
    fullscreen loop."""
    from usdrender.bench.lights import LightingRig
    from usdrender.bench.many_lights import light_field

    # blocks as small in the scene as at 1080p cull by their tangent planes
    rig = LightingRig(ctx, light_field(300, seed=3), 480, 270)
    entries = {}
    for model in ("preview_surface", "blinn_phong"):
        graph = rig.graph("tiled", shading_model=model)
        graph.execute()
        entries[model] = graph.passes[-1].grid.shaded_entries()
        rig.release_graph(graph)
    assert entries["preview_surface"] < 0.95 * entries["blinn_phong"]  # 0.89 here, 0.75 at 1080p
    reference = rig.image("fullscreen", shading_model="blinn_phong")
    got = rig.image("tiled", shading_model="blinn_phong")
    rig.release()
    peak = reference[..., :3].max()
    assert np.abs(got - reference).max() < 1e-3 * peak


BULB = '''
def SphereLight "%s" {
    float inputs:radius = %s
    float inputs:intensity = %s
    double3 xformOp:translate = %s
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
'''


@pytest.mark.parametrize("mode", ["fullscreen", *CULLED])
def test_light_range_window_matches_closed_form(render_to, stage_dir, mode):
    """With a cutoff that puts the range inside the view, every mode gives
    E = I cos / d^2 * saturate(1 - (d/R)^4)^2 with R = sqrt(I / cutoff), and 0 beyond R."""
    cutoff = 2.5
    stage = floor_stage(stage_dir, BULB % ("Bulb", 0.1, 400, "(0.5, 1.5, -0.25)"))
    out, _ = render_to(stage, pipeline="deferred_basic", resolution="96x96", overrides=[
        "lighting.shading_model=blinn_phong", "lighting.specular_strength=0",
        f"lighting.cutoff={cutoff}", f"lighting.mode={mode}",
        "lighting.shading_rate=full"])  # the closed form to 2e-3: every pixel's own loop
    P = channels_by_name(out / "position.exr", ("P.x", "P.y", "P.z"))
    to_light = np.array([0.5, 1.5, -0.25]) - P
    d2 = np.sum(to_light * to_light, axis=-1)
    intensity = 400 * math.pi * 0.1**2
    r2 = intensity / cutoff
    expected = 0.5 * intensity * (to_light[..., 1] / np.sqrt(d2)) / d2 * range_window(d2, r2)
    got = channels_by_name(out / "lighting.exr", ("R", "G", "B"))
    outside = d2 > r2
    assert 0.2 < outside.mean() < 0.8  # the range ends inside the view
    assert np.all(got[outside] == 0.0)
    np.testing.assert_allclose(got, np.repeat(expected[..., None], 3, -1), rtol=2e-3, atol=1e-6)
    # and the window matters: without it the edge of the range would be far brighter
    edge = (d2 > 0.8 * r2) & ~outside
    assert np.all(expected[edge] < 0.5 * (0.5 * intensity * to_light[..., 1] / d2**1.5)[edge])


def test_bad_lights_are_skipped_with_a_warning_in_every_mode(render_to, stage_dir):
    good = BULB % ("Good", 0.1, 400, "(0.5, 1.5, -0.25)")
    bad = (BULB % ("NanIntensity", 0.1, "nan", "(0, 1, 0)") + BULB % ("InfIntensity", 0.1, "inf", "(0, 1, 0)")
           + BULB % ("InfTransform", 0.1, 400, "(inf, 1, 0)") + BULB % ("ZeroRadius", 0, 400, "(0, 1, 0)")
           + BULB % ("NegativeRadius", -1, 400, "(0, 1, 0)"))
    clean_dir, dirty_dir = stage_dir / "clean", stage_dir / "dirty"
    clean_dir.mkdir()
    dirty_dir.mkdir()
    clean = floor_stage(clean_dir, good)
    dirty = floor_stage(dirty_dir, good + bad)
    # every pixel's own loop: volumes shades no other way, and the modes are compared bit for bit
    full = "lighting.shading_rate=full"
    ref, _ = render_to(clean, pipeline="deferred_basic", resolution="48x48",
                       overrides=["lighting.mode=fullscreen", full])
    expected = channels_by_name(ref / "lighting.exr", ("R", "G", "B", "A"))
    assert expected[..., :3].max() > 0
    for mode in ("fullscreen", *CULLED):
        out, manifest = render_to(dirty, pipeline="deferred_basic", resolution="48x48",
                                  overrides=[f"lighting.mode={mode}", full])
        got = channels_by_name(out / "lighting.exr", ("R", "G", "B", "A"))
        np.testing.assert_array_equal(got, expected)
        assert manifest["scene"]["lights"] == 1
        text = "\n".join(manifest["warnings"])
        for name, why in (("NanIntensity", "intensity"), ("InfIntensity", "intensity"),
                          ("InfTransform", "transform"), ("ZeroRadius", "radius"),
                          ("NegativeRadius", "radius")):
            assert f"/{name}: non-" in text and why in text.split(f"/{name}:")[1].split("\n")[0]


def test_saved_light_field_reads_back_to_the_same_scene(tmp_path):
    from usdrender.bench.many_lights import light_field, save_usda
    from usdrender.scene import extract_scene, open_stage, resolve_time

    scene = light_field(25, seed=5)
    assert 90_000 < scene.triangle_count < 110_000
    path = tmp_path / "field.usda"
    save_usda(scene, str(path))
    stage = open_stage(str(path))
    back = extract_scene(stage, resolve_time(stage, None), stage_path=str(path))
    assert back.triangle_count == scene.triangle_count and len(back.meshes) == len(scene.meshes)
    a, b = scene.lights, back.lights
    assert b.paths == a.paths
    np.testing.assert_allclose(b.position, a.position, atol=1e-9)
    np.testing.assert_allclose(b.color * b.radiant[:, None], a.color * a.radiant[:, None], rtol=1e-5)
    np.testing.assert_allclose(b.radius, a.radius, rtol=1e-6)
    assert not b.shadow_enable.any()  # the field's lights cast no shadows, in the file too
    np.testing.assert_allclose(back.camera.world, scene.camera.world, atol=1e-9)
    assert light_field(25, seed=5).lights.position.tolist() == a.position.tolist()  # seeded


@pytest.mark.parametrize(("tile_size", "size"), [(8, SIZE), (10, SIZE), (32, SIZE), (16, (131, 77))])
def test_tiled_matches_fullscreen_at_other_tile_sizes(ctx, fullscreen_of, tile_size, size):
    """Tiles of 2 x 2 and 8 x 8 blocks refine their lists; 10-pixel tiles, not made of whole
    4 x 4 blocks, shade the tile lists; at 131 x 77 the last tiles and blocks are cut by the
    screen's edge. All give the fullscreen image."""
    from usdrender.bench.lights import LightingRig
    from usdrender.bench.many_lights import light_field

    rig = LightingRig(ctx, light_field(300, seed=5), *size)
    reference = fullscreen_of(300, 5, size)
    graph = rig.graph("tiled", tile_size=tile_size)
    graph.execute()
    assert graph.passes[-1].grid.refined == (tile_size % 4 == 0)
    rig.release_graph(graph)
    got = rig.image("tiled", tile_size=tile_size)
    rig.release()
    peak = reference[..., :3].max()
    assert np.abs(got - reference).max() < 1e-3 * peak


@pytest.mark.parametrize("count", [3, 300])
def test_tiled_refines_only_long_tile_lists(ctx, fullscreen_of, count):
    """Tile lists averaging under REFINE_MIN_LIGHTS_PER_TILE lights are shaded as they are (the
    block lists would cost more to build than they save); longer ones are refined. Both give
    the fullscreen image."""
    from usdrender.bench.lights import LightingRig
    from usdrender.bench.many_lights import light_field
    from usdrender.passes.common.light_grid import REFINE_MIN_LIGHTS_PER_TILE

    rig = LightingRig(ctx, light_field(count, seed=5), *SIZE)
    reference = fullscreen_of(count, 5, SIZE)
    graph = rig.graph("tiled")
    graph.execute()
    grid = graph.passes[-1].grid
    per_tile = grid.pairs / (grid.tiles[0] * grid.tiles[1])
    assert (per_tile >= REFINE_MIN_LIGHTS_PER_TILE) == (count == 300) == grid.refined
    rig.release_graph(graph)
    got = rig.image("tiled")
    rig.release()
    peak = reference[..., :3].max()
    assert peak > 0 and np.abs(got - reference).max() < 1e-3 * peak


@pytest.mark.parametrize("rate", ["full", "half"])
def test_tiled_without_room_for_block_lists_shades_the_tile_lists(ctx, fullscreen_of, monkeypatch, rate):
    """Where the block lists would not fit a storage buffer, tiled shading reads the tile
    lists instead (the unrefined programs, compiled at the first such frame), at full and at
    half shading rate, and gives the refined lists' image to the bit: a light a block's list
    leaves out adds exactly 0 to its pixels, and both lists hold the lights in one order."""
    from usdrender.bench.lights import LightingRig
    from usdrender.bench.many_lights import light_field
    from usdrender.gpu.textures import read_texture
    from usdrender.passes.common import light_grid

    rig = LightingRig(ctx, light_field(300, seed=5), *SIZE)
    graph = rig.graph("tiled", shading_rate=rate)
    graph.execute()
    grid = graph.passes[-1].grid
    assert grid.refined and (graph.passes[-1].draws[0].rate is not None) == (rate == "half")
    refined = read_texture(graph.textures["lighting.out"])
    pairs, entries = grid.pairs, grid.shaded_entries()
    rig.release_graph(graph)
    assert entries > 2 * pairs
    monkeypatch.setattr(light_grid, "MAX_STORAGE_BYTES", 8 * pairs)  # tile lists fit, blocks not
    graph = rig.graph("tiled", shading_rate=rate)
    graph.execute()
    grid = graph.passes[-1].grid
    assert not grid.refined
    unrefined = read_texture(graph.textures["lighting.out"])
    np.testing.assert_array_equal(unrefined, refined)
    # the next frame knows the block lists would not fit and skips their dispatch
    dispatches = []
    run = grid.refine_program.run
    monkeypatch.setattr(grid.refine_program, "run", lambda *a: (dispatches.append(a), run(*a)))
    graph.execute()
    assert not grid.refined and dispatches == []
    # the same lists, sorted (test_any_order_the_culling_fills_a_list_in_gives_the_same_bits)
    np.testing.assert_array_equal(read_texture(graph.textures["lighting.out"]), unrefined)
    rig.release_graph(graph)
    rig.release()
    if rate == "full":  # the half rate's estimate is the loop's within its own bound
        reference = fullscreen_of(300, 5, SIZE)
        peak = reference[..., :3].max()
        assert peak > 0 and np.abs(unrefined - reference).max() < 1e-3 * peak


@pytest.mark.parametrize("mode", ["tiled", "clustered"])
def test_later_frames_cull_in_one_pass_and_redo_an_overflowing_one(ctx, mode):
    """After the first frame sizes per-cell slots, frames cull in one pass; a frame whose lists
    outgrow the slots is redone exactly. Every frame gives the fullscreen image."""
    from usdrender.bench.lights import LightingRig
    from usdrender.bench.many_lights import light_field
    from usdrender.gpu.textures import read_texture

    rig = LightingRig(ctx, light_field(300, seed=11), *SIZE)
    reference = rig.image("fullscreen")
    peak = reference[..., :3].max()
    graph = rig.graph(mode)
    grid = graph.passes[-1].grid
    for frame in range(4):
        if frame == 2:
            grid.capacity = 2  # slots too small: this frame overflows and is redone
        if frame == 3:  # block lists too small: refined again with room for them
            grid.block_capacity = 8
            grid.block_lists.release()
            grid.block_lists = ctx.buffer(reserve=4 * 8)
        graph.execute()
        assert grid.capacity > (0 if frame == 0 else 2)
        assert grid.refined == (mode == "tiled")
        if mode == "tiled":
            assert grid.block_capacity > grid.shaded_entries() > 8
        got = read_texture(graph.textures["lighting.out"])
        assert np.abs(got - reference).max() < 1e-3 * peak, f"frame {frame}"
    rig.release_graph(graph)
    rig.release()


def test_light_volume_polyhedron_contains_the_unit_sphere():
    from usdrender.passes.common.light_volumes import icosphere

    positions, faces = icosphere()
    tri = positions[faces].astype(np.float64)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    distance = np.einsum("ij,ij->i", n, tri[:, 0])
    assert len(faces) == 80 and distance.min() >= 1.0 - 1e-6  # outward (CCW) and outside
    assert distance.min() < 1.0 + 1e-5  # and no larger than needed


def test_lighting_mode_and_cutoff_are_validated():
    from usdrender.errors import InputError
    from usdrender.pipeline import load_pipeline

    with pytest.raises(InputError, match="lighting.mode"):
        load_pipeline(None, ["lighting.mode=deferred"], None)
    with pytest.raises(InputError, match="lighting.cutoff"):
        load_pipeline(None, ["lighting.cutoff=0"], None)
    assert load_pipeline(None, ["lighting.mode=clustered"], None).pass_named("lighting").params.mode \
        == "clustered"


def _cli(*args):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "usdrender", *args], capture_output=True, text=True,
                          timeout=300)


@pytest.mark.parametrize("args, message", [
    (["--count", "0"], "--count 0: light counts must be at least 1"),
    (["--count", "10,abc"], "expected comma-separated integers"),
    (["--count", "100000000000"], "--count 100000000000: too many lights for memory"),
    (["--modes", "tiled,magic"], "--modes tiled,magic: expected some of"),
    (["--kinds", "sphere,laser"], "--kinds sphere,laser: expected some of sphere, rect, disk, cylinder"),
])
def test_bench_lights_bad_input_exits_2_before_allocating(tmp_path, args, message):
    result = _cli("bench", "lights", *args, "--json", str(tmp_path / "b.json"))
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 2 and len(lines) == 1 and message in lines[0], result.stderr
    assert not (tmp_path / "b.json").exists()


def test_bench_lights_writes_records(tmp_path):
    """The records' shape, with each mode's cost per light and pixel against the same field
    under point lights (two modes: each adds its programs for both fields; in-process, since
    the process is not the subject)."""
    import json

    path = tmp_path / "b.json"
    result = invoke("bench", "lights", "--count", "40", "--modes", "forward,tiled",
                    "--res", "96x54", "--frames", "1", "--json", path)
    assert result.returncode == 0, result.stderr
    records = json.loads(path.read_text())
    assert [r["mode"] for r in records] == ["forward", "tiled"]
    for r in records:
        assert {"mode", "lights", "width", "height", "gbuffer_ms", "lighting_ms", "total_ms",
                "k_mean", "ideal_ms", "point_lighting_ms", "point_k_mean", "area_vs_point"} <= set(r)
        assert (r["lights"], r["width"], r["height"]) == (40, 96, 54)
        assert r["lighting_ms"] > 0 and r["ideal_ms"] > 0 and 0 < r["k_mean"] < 40
        assert r["total_ms"] == pytest.approx(r["gbuffer_ms"] + r["lighting_ms"])
        assert r["point_lighting_ms"] > 0 and 0 < r["point_k_mean"] < 40
        per_pair, point_per_pair = r["lighting_ms"] / r["k_mean"], r["point_lighting_ms"] / r["point_k_mean"]
        assert r["area_vs_point"] == pytest.approx(per_pair / point_per_pair)
    assert records[0]["gbuffer_ms"] == 0 and records[1]["gbuffer_ms"] > 0  # forward has none
    assert "÷ point" in result.stdout and "tiled" in result.stdout and "k_mean" in result.stdout


def test_modes_agree_under_an_orthographic_camera(render_to, stage_dir):
    bulbs = "".join(BULB % (f"B{i}", 0.05, 300 + 50 * i, f"({x}, {y}, {z})") for i, (x, y, z) in
                    enumerate([(0.5, 0.4, -0.25), (-0.8, 0.3, 0.6), (0.9, 1.0, 0.9), (-0.2, 5.0, 0)]))
    stage = floor_stage(stage_dir, bulbs)
    text = stage.read_text().replace('float focalLength = 50', 'token projection = "orthographic"')
    stage.write_text(text)
    images = {}
    for mode in ("fullscreen", *CULLED):
        out, manifest = render_to(stage, pipeline="deferred_basic", resolution="64x64",
                                  overrides=[f"lighting.mode={mode}", "lighting.cutoff=2"])
        assert manifest["camera"]["projection"] == "orthographic"
        images[mode] = channels_by_name(out / "lighting.exr", ("R", "G", "B"))
    ref = images["fullscreen"]
    peak = ref.max()
    assert peak > 0 and 0.05 < (ref.max(axis=-1) == 0).mean() < 0.95  # ranges end in view
    for mode in CULLED:
        assert np.abs(images[mode] - ref).max() < 1e-3 * peak, mode


def test_any_order_the_culling_fills_a_list_in_gives_the_same_bits(ctx, monkeypatch):
    """The culling's atomics fill each cell's list in whatever order its invocations ran, and
    the shading adds lights in list order: the lists are sorted before shading, so lists
    shuffled before the sort give the image of unshuffled ones to the bit. Lists of up to
    SHORT_LIST lights and longer ones (sorted two ways) are both shuffled here."""
    from usdrender.bench.lights import LightingRig
    from usdrender.bench.many_lights import light_field
    from usdrender.passes.common import light_grid
    from usdrender.passes.common.light_grid import LightGrid

    monkeypatch.setattr(light_grid, "SHORT_LIST", SHORT_LIST := 32)  # both ways at this size
    rig = LightingRig(ctx, light_field(300, seed=5), *SIZE)
    plain = rig.image("tiled")
    sort, seen = LightGrid._sort, []

    def shuffled_then_sorted(grid, context, counts):
        lists = np.frombuffer(grid.lists.read(), np.uint32).copy()
        ranges = np.frombuffer(grid.ranges.read(), np.uint32).reshape(-1, 2)
        rng = np.random.default_rng(1)
        for offset, count in ranges[counts >= 2]:
            lists[offset:offset + count] = rng.permutation(lists[offset:offset + count])
        grid.lists.write(lists.tobytes())
        sort(grid, context, counts)
        after = np.frombuffer(grid.lists.read(), np.uint32)
        seen.append((counts, [np.sort(lists[o:o + c]).tolist() == after[o:o + c].tolist()
                              for o, c in ranges]))

    monkeypatch.setattr(LightGrid, "_sort", shuffled_then_sorted)
    got = rig.image("tiled")
    rig.release()
    (counts, sorted_lists), = seen
    assert counts.max() > SHORT_LIST and ((counts >= 2) & (counts <= SHORT_LIST)).any()
    assert all(sorted_lists)
    np.testing.assert_array_equal(got, plain)
