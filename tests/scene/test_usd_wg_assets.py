"""The USD Working Group schema tests render, and their silhouettes agree with the usdrecord
screenshots shipped beside them (rendered with a camera light and the stage framed, so the
comparison is of coverage, not of shading)."""

from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from helpers.assets import SHARED_ASSETS

from usdrender.output.images import channels_by_name

pytestmark = [pytest.mark.assets, pytest.mark.gl]

SCHEMA_TESTS = SHARED_ASSETS / "usd-wg" / "schemaTests" / "usdGeom"
# stage, screenshot, least intersection-over-union of the covered pixels
CASES = [
    ("meshes/5_face/5_face.usda", 0.9),
    ("meshes/doubleSided/doubleSided_quad.usda", 0.9),
    ("meshes/singleSided/singleSided.usda", 0.9),
    ("meshes/mixed_faceVertexCounts/mixed.usda", 0.9),
    ("meshes/quad_mesh/quads.usda", 0.9),
    ("meshes/triangled_mesh/triangles.usda", 0.9),
    ("meshes/subdiv_none/subdiv_none.usda", 0.9),
    ("meshes/subdiv_catmullClark/subdiv_catmullClark.usda", 0.9),
    ("primitives/all_primitives.usda", 0.85),
    ("primitives/cone.usda", 0.85),
    ("primitives/cube.usda", 0.9),
    ("primitives/cylinder.usda", 0.85),
    ("primitives/sphere.usda", 0.8),
    ("primitives/capsule.usda", 0.65),  # usdrecord frames it closer; the shape matches
    # usdrecord frames it tightly; ours keeps a 5 % margin (camera.FRAMING_MARGIN)
    ("transforms/scopes_and_xforms_nested.usda", 0.75),
]


def _screenshot(stage: Path) -> Path:
    (shot,) = (stage.parent / "screenshots").glob(f"{stage.stem}_usdrecord_*.png")
    return shot


@pytest.mark.parametrize("name, least_iou", CASES, ids=[c[0].split("/")[-1] for c in CASES])
def test_silhouette_matches_usdrecord(render_to, name, least_iou):
    stage = SCHEMA_TESTS / name
    ref = oiio.ImageBuf(str(_screenshot(stage))).get_pixels()
    h, w = ref.shape[:2]
    out, manifest = render_to(stage, resolution=f"{w // 2}x{h // 2}")
    ours = channels_by_name(out / "beauty.exr", ("A",))[..., 0] > 0
    theirs = ref[: h // 2 * 2 : 2, : w // 2 * 2 : 2, 3] > 0.5
    iou = (ours & theirs).sum() / (ours | theirs).sum()
    assert iou >= least_iou


def test_every_schema_test_stage_renders_or_says_why(render_to):
    from usdrender.errors import InputError

    failures = []
    for stage in sorted(SCHEMA_TESTS.rglob("*.usda")):
        try:
            out, _ = render_to(stage, resolution="32x24")
            assert (out / "beauty.png").is_file()
        except InputError as exc:
            failures.append((stage.name, str(exc)))
    # only the deliberately empty mesh has nothing to draw
    assert [name for name, _ in failures] == ["empty.usda"]
    assert "no renderable geometry" in failures[0][1]


def test_shading_is_lit_and_upright(render_to):
    """Not flipped: in the cube screenshot and ours, the lit cube is in the middle and the
    image mean is of the same order."""
    stage = SCHEMA_TESTS / "primitives" / "cube.usda"
    ref = oiio.ImageBuf(str(_screenshot(stage))).get_pixels()[..., :3]
    out, _ = render_to(stage, resolution=f"{ref.shape[1]}x{ref.shape[0]}")
    ours = oiio.ImageBuf(str(out / "beauty.png")).get_pixels()
    covered = ours.max(-1) > 0.05
    ref_covered = ref.max(-1) > 0.05
    assert 0.4 < ours[covered].mean() / ref[ref_covered].mean() < 1.6
    assert np.abs(np.argwhere(covered).mean(0) - np.argwhere(ref_covered).mean(0)).max() < 10


def _quadrant_chroma(img: np.ndarray) -> np.ndarray:
    """Median chromaticity (rgb / sum) of the saturated pixels in each image quadrant."""
    h, w = img.shape[:2]
    out = []
    for rows in (slice(0, h // 2), slice(h // 2, h)):
        for cols in (slice(0, w // 2), slice(w // 2, w)):
            q = img[rows, cols, :3].reshape(-1, 3)
            saturated = q[(q.max(1) - q.min(1)) > 0.15]
            chroma = saturated / saturated.sum(1, keepdims=True)
            out.append(np.median(chroma, axis=0))
    return np.array(out)


def test_texture_coordinates_match_usdview(render_to):
    """TextureCoordinateTest: four textured quads whose colours name their corner. A flipped
    or transposed st, or a texture read in the wrong colour space, moves or changes them."""
    folder = SHARED_ASSETS / "usd-wg" / "TextureCoordinateTest"
    ref = oiio.ImageBuf(str(folder / "screenshot" / "TextureCoordinateTest_usdview.png")).get_pixels()
    out, _ = render_to(folder / "TextureCoordinateTest.usda", pipeline="deferred_basic",
                       resolution="200x150")
    ours = oiio.ImageBuf(str(out / "beauty.png")).get_pixels()
    # our Reinhard tone map desaturates a little; a raw-read sRGB texture loses about 0.2
    np.testing.assert_allclose(_quadrant_chroma(ours), _quadrant_chroma(ref[..., :3]), atol=0.1)


@pytest.mark.parametrize("stage", sorted(
    [p for p in (SHARED_ASSETS / "openusd").rglob("*.usda")]
    + [SHARED_ASSETS / "usd-wg" / "Teapot" / "Teapot.usd",
       SHARED_ASSETS / "usd-wg" / "TextureTransformTest" / "TextureTransformTest.usd",
       SHARED_ASSETS / "usd-wg" / "TextureCoordinateTest" / "TextureCoordinateTest.usda"]),
    ids=lambda p: p.name)
def test_shared_sample_stages_render(render_to, stage):
    out, manifest = render_to(stage, resolution="48x36")
    assert (out / "beauty.png").is_file()
    assert (channels_by_name(out / "beauty.exr", ("A",)) > 0).mean() > 0.01
