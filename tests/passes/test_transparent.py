"""Forward transparency over the deferred image: premultiplied blending in back-to-front
order, depth-tested against the opaque depth, lit like opaque surfaces; cutouts in the
G-buffer."""

import numpy as np
import pytest
from helpers.scenes_post import SUN, look_at_camera, materials, quad
from helpers.stages import write_stage

from usdrender.output.images import channels_by_name

pytestmark = pytest.mark.gl

RGBA = ("R", "G", "B", "A")
# AO off: the G-buffer of the opaque renders holds the panels, so AO would differ
BASE = ["aovs=[lighting, transparent]", "output.exr_precision=float", "lighting.occlusion=null",
        "lighting.ambient=[0.1, 0.1, 0.1]",
        "transparent.ambient=[0.1, 0.1, 0.1]",
        # shadows off: an opaque panel casts and a transparent one does not, so the renders
        # composed here would differ by the panels' shadows (tests/passes/test_shadows.py has those)
        "lighting.shadows.enable=false", "transparent.shadows.enable=false",
        # every pixel's own loop: an opaque panel's outline sends the wall around it to the full
        # loop in one render and not in another, and the renders are composed to 2e-3
        "lighting.shading_rate=full"]


def _stage(folder, name, far_opacity=None, near_opacity=None, threshold=0.0):
    """A grey back wall, an opaque blue post in front, and two coloured panels between them
    (far: red, near: green); an opacity of None hides that panel."""
    def panel(opacity):
        return {"opacity": 1.0 if opacity is None else opacity, "opacityThreshold": threshold}

    body = (look_at_camera((0, 0, 6), (0, 0, 0), focal=35, aperture=24, vertical_aperture=24) + SUN
            + materials(Wall={"diffuseColor": "(0.5, 0.5, 0.5)"},
                        Post={"diffuseColor": "(0.1, 0.2, 0.8)"},
                        Far={"diffuseColor": "(0.9, 0.1, 0.1)", **panel(far_opacity)},
                        Near={"diffuseColor": "(0.1, 0.9, 0.1)", "roughness": 0.3,
                              **panel(near_opacity)})
            + quad("Wall", [(-3, -3, -1), (3, -3, -1), (3, 3, -1), (-3, 3, -1)], "Wall")
            + quad("Post", [(-0.3, -3, 1.5), (0.3, -3, 1.5), (0.3, 3, 1.5), (-0.3, 3, 1.5)], "Post")
            + (quad("Far", [(-1.5, -1.2, 0), (0.6, -1.2, 0), (0.6, 1.2, 0), (-1.5, 1.2, 0)], "Far")
               if far_opacity is not None else "")
            + (quad("Near", [(-0.6, -0.8, 0.8), (1.5, -0.8, 0.8), (1.5, 0.8, 0.8), (-0.6, 0.8, 0.8)],
                    "Near") if near_opacity is not None else ""))
    (folder / name).mkdir()
    return write_stage(folder / name, body)


def _render(render_to, stage):
    out, manifest = render_to(stage, resolution="64x64", overrides=BASE)
    return channels_by_name(out / "transparent.exr", RGBA), manifest


def test_transparent_panels_blend_back_to_front(render_to, stage_dir):
    background, _ = _render(render_to, _stage(stage_dir, "bg"))
    far, _ = _render(render_to, _stage(stage_dir, "far", far_opacity=1.0))
    near, _ = _render(render_to, _stage(stage_dir, "near", near_opacity=1.0))
    both, manifest = _render(render_to, _stage(stage_dir, "both", 0.5, 0.4))
    assert manifest["stats"]["transparent_objects"] == 2
    a_far, a_near = 0.5, 0.4
    # premultiplied "over", far panel first: the order matters since the colours differ
    expected = background.copy()
    on_far = np.abs(far - background).max(-1) > 1e-4
    on_near = np.abs(near - background).max(-1) > 1e-4
    expected[on_far] = a_far * far[on_far] + (1 - a_far) * expected[on_far]
    expected[on_near] = a_near * near[on_near] + (1 - a_near) * expected[on_near]
    wrong_order = background.copy()
    wrong_order[on_near] = a_near * near[on_near] + (1 - a_near) * wrong_order[on_near]
    wrong_order[on_far] = a_far * far[on_far] + (1 - a_far) * wrong_order[on_far]
    overlap = on_far & on_near
    assert overlap.sum() > 50 and on_far.sum() > overlap.sum() + 50
    assert np.abs(expected - wrong_order)[overlap].max() > 0.05
    np.testing.assert_allclose(both[..., :3], expected[..., :3], atol=2e-3)
    # the opaque post hides the panels: there the image is the background's
    post = (np.abs(far - background).max(-1) <= 1e-4) & (np.abs(near - background).max(-1) <= 1e-4)
    np.testing.assert_allclose(both[post], background[post], atol=1e-5)
    # the lighting AOV (deferred only) does not contain them
    assert np.abs(both - background)[overlap].max() > 0.05


HYBRID = """\
version: 1
passes:
  - gbuffer: {}
  - lighting: {}
  - transparent: {source: lighting}
  - tonemap: {source: hdr.transparent}
  - display: {}
aovs: [lighting]
"""


def test_forward_pipeline_treats_opacity_like_deferred(render_to, stage_dir):
    stage = _stage(stage_dir, "both", 0.5, 0.4)
    pipeline = stage_dir / "hybrid.yaml"
    pipeline.write_text(HYBRID)
    deferred, _ = render_to(stage, pipeline=str(pipeline), resolution="64x64",
                            overrides=["output.exr_precision=float"])
    forward, _ = render_to(stage, pipeline="forward", resolution="64x64",
                           overrides=["output.exr_precision=float"])
    a = channels_by_name(deferred / "beauty.exr", RGBA)
    b = channels_by_name(forward / "beauty.exr", RGBA)
    assert np.abs(a - b).max() < 1e-3 * a.max()


@pytest.mark.parametrize("opacity, visible", [(0.3, False), (0.7, True)])
def test_cutout_stays_in_gbuffer(render_to, stage_dir, opacity, visible):
    background, _ = _render(render_to, _stage(stage_dir, "bg"))
    solid, _ = _render(render_to, _stage(stage_dir, "solid", far_opacity=1.0))
    cut, manifest = _render(render_to, _stage(stage_dir, "cut", far_opacity=opacity, threshold=0.5))
    assert manifest["stats"]["transparent_objects"] == 0
    np.testing.assert_allclose(cut, solid if visible else background, atol=1e-5)


@pytest.mark.parametrize("pipeline", ["deferred_basic", "forward_only"])
def test_pipeline_without_transparent_pass_draws_them_opaque_and_warns(render_to, stage_dir, pipeline):
    """Every built-in pipeline draws every prim: without a transparent pass, transparent panels
    are drawn opaque (the same image as the panels at opacity 1), with one warning."""
    if pipeline == "forward_only":
        path = stage_dir / "forward_only.yaml"
        path.write_text("version: 1\npasses:\n  - forward: {}\n  - tonemap: {source: lighting}\n"
                        "  - display: {}\naovs: [lighting]\n")
        pipeline = str(path)
    translucent, manifest = render_to(_stage(stage_dir, "both", 0.5, 0.4), pipeline=pipeline,
                                      resolution="48x48")
    opaque, clean = render_to(_stage(stage_dir, "solid", 1.0, 1.0), pipeline=pipeline,
                              resolution="48x48")
    warned = [w for w in manifest["warnings"] if "drawn opaque" in w]
    assert warned == ["2 prim(s) with transparent materials drawn opaque: the pipeline has no "
                      "transparent pass (first: /Far)"]
    assert not [w for w in clean["warnings"] if "drawn opaque" in w]
    a = channels_by_name(translucent / "lighting.exr", RGBA)
    b = channels_by_name(opaque / "lighting.exr", RGBA)
    np.testing.assert_allclose(a, b, atol=1e-3)


def test_default_pipeline_does_not_warn_about_transparency(render_to, stage_dir):
    _, manifest = render_to(_stage(stage_dir, "both", 0.5, 0.4), resolution="32x32")
    assert not [w for w in manifest["warnings"] if "drawn opaque" in w]
    assert manifest["stats"]["transparent_objects"] == 2
