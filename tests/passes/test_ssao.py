"""SSAO and GTAO against a CPU ray-cast ambient obscurance of a box in a room corner, and
the occlusion applied to the ambient term only."""

import numpy as np
import pytest
from helpers.post_reference import raycast_ao
from helpers.scenes_post import corner_boxes, corner_stage
from helpers.stages import DEFAULT_SCENE

from usdrender.output.images import channels_by_name

pytestmark = pytest.mark.gl

RADIUS = 0.5
# measured on llvmpipe at 120x90 (mean absolute error over all covered pixels / over the
# pixels the reference sees occluded): full resolution ssao 0.018 / 0.093, gtao 0.019 / 0.108;
# half resolution (AO at 60x45, upsampled) ssao 0.021 / 0.111, gtao 0.022 / 0.130
BOUNDS = {("ssao", False): (0.03, 0.13), ("gtao", False): (0.03, 0.15),
          ("ssao", True): (0.035, 0.16), ("gtao", True): (0.035, 0.17)}


@pytest.mark.parametrize("method, half", list(BOUNDS), ids=lambda v: str(v))
def test_ao_matches_cpu_raycast_in_room_corner(render_to, stage_dir, method, half):
    out, _ = render_to(corner_stage(stage_dir), resolution="120x90",
                       overrides=[f"ssao.method={method}", f"ssao.radius={RADIUS}",
                                  f"ssao.half_resolution={str(half).lower()}",
                                  "aovs=[ssao, position, normal]"])
    ao = channels_by_name(out / "ssao.exr", ("ao",))[..., 0]
    P = channels_by_name(out / "position.exr", ("P.x", "P.y", "P.z")).astype(np.float64)
    N = channels_by_name(out / "normal.exr", ("N.x", "N.y", "N.z")).astype(np.float64)
    covered = np.linalg.norm(N, axis=-1) > 0.5
    assert covered.mean() > 0.7
    ref = raycast_ao(P[covered], N[covered], corner_boxes(), RADIUS)
    got = ao[covered]
    occluded = ref < 0.95
    mae, mae_occluded = np.abs(got - ref).mean(), np.abs(got - ref)[occluded].mean()
    print(f"{method} half={half}: MAE {mae:.4f}, over occluded pixels {mae_occluded:.4f}")
    assert mae < BOUNDS[method, half][0] and mae_occluded < BOUNDS[method, half][1]
    # the creases and the box's contact are dark, the open floor is not
    assert got[ref < 0.6].mean() < (0.9 if half else 0.85)
    assert got[ref > 0.99].mean() > 0.98
    assert (ao[~covered] == 1.0).all()


def test_ao_multiplies_only_the_ambient_term(render_to, stage_dir):
    stage = corner_stage(stage_dir)
    base = ["aovs=[lighting, albedo, ssao]", "output.exr_precision=float"]
    lit, _ = render_to(stage, resolution="64x48", overrides=base + ["lighting.ambient=[0.3, 0.2, 0.1]"])
    dark, _ = render_to(stage, resolution="64x48", overrides=base + ["lighting.ambient=[0, 0, 0]"])
    ao = channels_by_name(lit / "ssao.exr", ("ao",))
    albedo = channels_by_name(lit / "albedo.exr", ("R", "G", "B"))
    diff = (channels_by_name(lit / "lighting.exr", ("R", "G", "B"))
            - channels_by_name(dark / "lighting.exr", ("R", "G", "B")))
    expected = np.array([0.3, 0.2, 0.1]) * albedo * ao
    assert ao.min() < 0.7  # there is occlusion to apply
    # lighting is a half-float target: each image carries up to half an ulp of rounding
    lit_values = channels_by_name(lit / "lighting.exr", ("R", "G", "B"))
    np.testing.assert_allclose(diff, expected, atol=2e-4 + 2.0**-11 * np.abs(lit_values).max())


@pytest.mark.parametrize("old, new, message", [
    ("radius: 0.5 ", "radius: -1 ", "passes[1].ssao.radius: input should be greater than 0 (got -1)"),
    ("samples: 16", "samples: 0", "passes[1].ssao.samples: input should be greater than or equal to 1"),
    ("method: ssao", "method: hbao", "passes[1].ssao.method: input should be 'ssao' or 'gtao'"),
    ("      occlusion: ssao", "      ambient: [-1, 0, 0]\n      occlusion: ssao",
     "passes[2].lighting.ambient: each component must be >= 0"),
])
def test_ssao_parameters_are_validated(tmp_path, old, new, message):
    from usdrender.errors import InputError
    from usdrender.pipeline import load_pipeline, resolve_pipeline_path

    text = resolve_pipeline_path("default").read_text()
    assert old in text
    path = tmp_path / "p.yaml"
    path.write_text(text.replace(old, new))
    with pytest.raises(InputError) as info:
        load_pipeline(str(path))
    assert message in str(info.value) and "p.yaml:" in str(info.value)


def test_default_scene_writes_ssao_aov(render_to):
    out, manifest = render_to(DEFAULT_SCENE, resolution="64x36")
    assert "ssao.exr" in {f["file"] for f in manifest["files"]}
    ao = channels_by_name(out / "ssao.exr", ("ao",))
    assert 0.0 < ao.min() < 0.9 and ao.max() == 1.0  # contact shadows under the spheres


def test_the_upsample_puts_each_reduced_texel_at_the_pixel_it_was_computed_for():
    """SSAO and SSR compute reduced texel q at G-buffer pixel q * scale; their upsample must
    put it there (a block's centre is half a pixel off at scale 2). On a surface of one depth
    the bilinear weights then rebuild a field linear in the pixel's position exactly: here
    each texel holds its pixel's coordinates, so the upsample must return each pixel's own."""
    from usdrender.gpu.context import create_context
    from usdrender.gpu.shaders import ProgramCache

    scale, low_size = 2, (12, 8)
    size = (low_size[0] * scale, low_size[1] * scale)
    ctx = create_context()
    try:
        program = ProgramCache(ctx).program("fullscreen.vert", "depth_upsample.frag")
        qx, qy = np.meshgrid(np.arange(low_size[0]), np.arange(low_size[1]))
        low = np.stack([qx * scale, qy * scale, np.zeros_like(qx), np.ones_like(qx)], -1)
        low_tex = ctx.texture(low_size, 4, low.astype(np.float32).tobytes(), dtype="f4")
        depth = ctx.texture(size, 1, np.full(size[::-1], 0.5, np.float32).tobytes(), dtype="f4")
        for tex in (low_tex, depth):
            tex.filter = (ctx.NEAREST, ctx.NEAREST)
        target = ctx.texture(size, 4, dtype="f4")
        fbo = ctx.framebuffer([target])
        near, far = 0.1, 100.0  # a perspective projection, column-major as GLSL reads it
        projection = np.array([[1, 0, 0, 0], [0, 1, 0, 0],
                               [0, 0, -(far + near) / (far - near), -1],
                               [0, 0, -2 * far * near / (far - near), 0]], np.float32)
        program.textures(u_low=low_tex, u_depth=depth)
        program.set("u_projection", projection.tobytes())
        program.uniforms(u_scale=scale, u_empty=(0.0, 0.0, 0.0, 0.0))
        fbo.use()
        ctx.vertex_array(program.mgl, []).render(vertices=3)
        got = np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32).reshape(
            size[1], size[0], 4)
    finally:
        ctx.release()
    px, py = np.meshgrid(np.arange(size[0]), np.arange(size[1]))
    inside = (slice(0, size[1] - scale), slice(0, size[0] - scale))  # the last texel clamps
    np.testing.assert_allclose(got[..., 0][inside], px[inside], atol=1e-4)
    np.testing.assert_allclose(got[..., 1][inside], py[inside], atol=1e-4)
