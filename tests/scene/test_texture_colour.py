"""Texture colour spaces through OpenColorIO: colorSpace metadata and sourceColorSpace, converted
into the working space on decode, data and raw textures left alone, unknown spaces warned about;
every expectation computed with OCIO's CPU processor independently of the renderer."""

import numpy as np
import PyOpenColorIO as ocio
import pytest
from test_textures import SIZE, _albedo, _quadrants, _stage, _write_texture, srgb_decode

from usdrender.errors import InputError

pytestmark = pytest.mark.gl

# in-gamut colours in both spaces, so nothing clamps in the 16-bit albedo target
ACES_BLOCKS = np.array([[[0.6, 0.2, 0.1], [0.2, 0.5, 0.15]], [[0.15, 0.2, 0.55], [0.4, 0.4, 0.4]]],
                       np.float32)
ACES_TEXELS = np.repeat(np.repeat(ACES_BLOCKS, 16, axis=0), 16, axis=1)


def _ocio(src: str, dst: str, rgb: np.ndarray) -> np.ndarray:
    cfg = ocio.Config.CreateFromFile("ocio://default")
    out = np.ascontiguousarray(rgb, dtype=np.float32).reshape(-1, 1, 3).copy()
    cfg.getProcessor(src, dst).getDefaultCPUProcessor().applyRGB(out)
    return out.reshape(rgb.shape)


def _file_with_space(space: str, name: str = "tex.exr") -> str:
    return f'@./{name}@ (\n                colorSpace = "{space}"\n            )'


def test_acescg_texture_renders_as_its_lin_rec709_conversion(render_to, stage_dir, tmp_path):
    tagged_dir = stage_dir / "tagged"
    tagged_dir.mkdir()
    _write_texture(tagged_dir, "tex.exr", ACES_TEXELS, "float")
    tagged, _ = _albedo(render_to, _stage(tagged_dir, file=_file_with_space("acescg")))
    converted_dir = stage_dir / "converted"
    converted_dir.mkdir()
    _write_texture(converted_dir, "tex.exr", _ocio("ACEScg", "Linear Rec.709 (sRGB)", ACES_TEXELS),
                   "float")
    reference, _ = _albedo(render_to, _stage(converted_dir, file="@./tex.exr@"))
    np.testing.assert_allclose(tagged, reference, atol=2e-4)
    # and the conversion is not the identity: the untagged file reads differently
    untagged, _ = _albedo(render_to, _stage(tagged_dir, file="@./tex.exr@"))
    assert np.abs(untagged - reference).max() > 0.05


def test_raw_source_colour_space_wins_over_metadata(render_to, stage_dir):
    _write_texture(stage_dir, "tex.exr", ACES_TEXELS, "float")
    img, _ = _albedo(render_to, _stage(stage_dir, 'token inputs:sourceColorSpace = "raw"',
                                       file=_file_with_space("acescg")))
    np.testing.assert_allclose(_quadrants(img)["tl"], ACES_BLOCKS[0, 0], atol=1e-3)


@pytest.mark.parametrize("space", ["Raw", "lin_rec709"])
def test_data_and_working_space_tags_leave_texels_alone(render_to, stage_dir, space):
    _write_texture(stage_dir, "tex.exr", ACES_TEXELS, "float")
    img, _ = _albedo(render_to, _stage(stage_dir, file=_file_with_space(space)))
    np.testing.assert_allclose(_quadrants(img)["tr"], ACES_BLOCKS[0, 1], atol=1e-3)


def test_srgb_tag_on_a_float_file_is_decoded(render_to, stage_dir):
    _write_texture(stage_dir, "tex.exr", ACES_TEXELS, "float")
    img, _ = _albedo(render_to, _stage(stage_dir, file=_file_with_space("srgb_texture")))
    np.testing.assert_allclose(_quadrants(img)["bl"], srgb_decode(ACES_BLOCKS[1, 0]), atol=1e-3)


def test_data_inputs_ignore_colour_tags(render_to, stage_dir):
    """A roughness texture tagged ACEScg is data: its texel is the roughness."""
    from usdrender.output.images import channels_by_name

    _write_texture(stage_dir, "tex.exr", ACES_TEXELS, "float")
    stage = _stage(stage_dir, file=_file_with_space("acescg"), normal_map=(
        "float inputs:roughness.connect = </Looks/M/Tex.outputs:r>"))
    out, _ = render_to(stage, resolution=f"{SIZE}x{SIZE}")
    rough = channels_by_name(out / "material.exr", ("roughness",))[..., 0]
    assert _quadrants(rough[..., None])["tl"][0] == pytest.approx(0.6, abs=2e-3)


def test_working_space_acescg_converts_srgb_textures(render_to, stage_dir):
    _write_texture(stage_dir)  # 8-bit sRGB blocks of 128
    img, _ = _albedo(render_to, _stage(stage_dir, 'token inputs:sourceColorSpace = "sRGB"'),
                     overrides=["colour.working_space=ACEScg"])
    want = _ocio("sRGB Encoded Rec.709 (sRGB)", "ACEScg", np.array([[128 / 255, 0, 0]], np.float32))[0]
    np.testing.assert_allclose(_quadrants(img)["tl"], want, atol=2e-3)
    assert want[1] > 0.01  # red picks up green in ACEScg: a real gamut change, not a decode


def test_unknown_colour_space_warns_naming_the_material_and_reads_auto(render_to, stage_dir):
    _write_texture(stage_dir)
    stage = _stage(stage_dir, file=_file_with_space("no_such_space", "tex.png"))
    img, manifest = _albedo(render_to, stage)
    assert any("/Looks/M" in w and "no_such_space" in w for w in manifest["warnings"])
    np.testing.assert_allclose(_quadrants(img)["tl"], [srgb_decode(128 / 255), 0, 0], atol=0.01)
    with pytest.raises(InputError, match="no_such_space"):
        _albedo(render_to, stage, strict=True)


def test_materialx_colorspace_attribute_converts_like_metadata(render_to, stage_dir):
    """A MaterialX image with colorspace="acescg" in a .mtlx file: the same conversion."""
    from test_materialx import MTLX, _mtlx_stage

    _write_texture(stage_dir, "tex.exr", ACES_TEXELS, "float")
    document = MTLX.replace('value="tex.png" colorspace="srgb_texture"',
                            'value="tex.exr" colorspace="acescg"')
    img, manifest = _albedo(render_to, _mtlx_stage(stage_dir, document))
    assert not manifest["warnings"] or all("colour space" not in w for w in manifest["warnings"])
    want = _ocio("ACEScg", "Linear Rec.709 (sRGB)", ACES_BLOCKS[0, 1][None])[0]
    np.testing.assert_allclose(_quadrants(img)["tr"], want, atol=2e-3)
