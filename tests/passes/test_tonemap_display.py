"""Tone-map operators against numpy versions of their formulas, and the GPU display transform
(OCIO's generated GLSL) against OCIO's CPU processor."""

import numpy as np
import OpenImageIO as oiio
import PyOpenColorIO as ocio
import pytest
from helpers.post_reference import tonemap_reference
from helpers.stages import small_lit_stage

from usdrender.output.images import channels_by_name

pytestmark = pytest.mark.gl

RGB = ("R", "G", "B")
OPERATORS = ["reinhard", "reinhard_extended", "aces_fitted", "khronos_pbr_neutral", "agx", "none"]


@pytest.fixture(scope="module")
def stage(tmp_path_factory):
    """The default pipeline's every pass on a small stage with a sky and an emissive patch
    (values past 3 after exposure), so the tone curves' bright ends are exercised."""
    return small_lit_stage(tmp_path_factory.mktemp("stage"))


@pytest.mark.parametrize("operator", OPERATORS)
def test_tonemap_operator_matches_formula(render_to, stage, operator):
    out, _ = render_to(stage, resolution="64x36",
                       overrides=[f"tonemap.operator={operator}", "tonemap.exposure=1.5",
                                  "tonemap.white_point=3", "output.exr_precision=float",
                                  "aovs=[tonemapped]"])
    hdr = channels_by_name(out / "beauty.exr", RGB)
    got = channels_by_name(out / "tonemapped.exr", RGB)
    expected = tonemap_reference(hdr, operator, 1.5, white_point=3.0)
    assert (hdr * 2**1.5).max() > 3.0  # the bright end of each curve is exercised
    np.testing.assert_allclose(got, expected, atol=2e-5, rtol=2e-5)


def _read_png(path) -> np.ndarray:
    png = oiio.ImageInput.open(str(path))
    pixels = png.read_image(format="uint8").astype(float)
    png.close()
    return pixels


def _cpu_display(image: np.ndarray, config: str, colour: dict) -> np.ndarray:
    cfg = ocio.Config.CreateFromFile(config)
    cpu = cfg.getProcessor(ocio.DisplayViewTransform(
        src=colour["working_space"], display=colour["display"], view=colour["view"])
    ).getDefaultCPUProcessor()
    image = np.array(image, dtype=np.float32, order="C")  # a copy: applyRGB works in place
    cpu.applyRGB(image)
    return np.clip(np.rint(image * 255), 0, 255)


@pytest.mark.parametrize("overrides", [
    [],                                   # our tone map, then the Un-tone-mapped view
    ["tonemap.operator=none"],            # ACES 2.0 SDR: OCIO's 2D LUT textures on the GPU
], ids=["untonemapped_view", "aces2_view"])
def test_gpu_display_matches_ocio_cpu(render_to, stage, overrides):
    out, manifest = render_to(stage, resolution="96x54",
                              overrides=overrides + ["aovs=[tonemapped]", "output.exr_precision=float"])
    assert manifest["stats"]["display"] == "ocio-gpu"
    tonemapped = channels_by_name(out / "tonemapped.exr", RGB)
    expected = _cpu_display(tonemapped, manifest["colour"]["config"], manifest["colour"])
    got = _read_png(out / "beauty.png")
    assert got.mean() > 20  # not black
    assert np.abs(got - expected).max() <= 1.0


CUBE_SIZE = 9


def _lut_config(folder) -> str:
    """A config whose only view is a 3D LUT, so the GPU path uploads a 3D texture."""
    g = np.linspace(0, 1, CUBE_SIZE)
    b, gg, r = np.meshgrid(g, g, g, indexing="ij")  # .cube: red varies fastest
    rgb = np.stack([r, gg, b], -1).reshape(-1, 3)
    lut = np.stack([rgb[:, 0] ** 0.5, 0.5 * rgb[:, 1] + 0.5 * rgb[:, 2] ** 2, rgb[:, 2] ** 1.5], -1)
    (folder / "look.cube").write_text(f"LUT_3D_SIZE {CUBE_SIZE}\n" +
                                      "".join(f"{x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in lut))
    (folder / "lut.ocio").write_text(f"""ocio_profile_version: 2
search_path: {folder}
roles: {{default: lin, scene_linear: lin}}
displays:
  Test:
    - !<View> {{name: Lut, colorspace: lut}}
colorspaces:
  - !<ColorSpace> {{name: lin}}
  - !<ColorSpace>
    name: lut
    from_scene_reference: !<FileTransform> {{src: look.cube, interpolation: linear}}
""")
    return str(folder / "lut.ocio")


def test_gpu_display_with_3d_lut_matches_ocio_cpu(render_to, stage, tmp_path):
    config = _lut_config(tmp_path)
    out, manifest = render_to(stage, resolution="96x54",
                              overrides=[f"colour.config={config}", "colour.working_space=lin",
                                         "aovs=[tonemapped]", "output.exr_precision=float"])
    tonemapped = channels_by_name(out / "tonemapped.exr", RGB)
    expected = _cpu_display(tonemapped, config, manifest["colour"])
    got = _read_png(out / "beauty.png")
    assert np.abs(got - expected).max() <= 1.0
    # the LUT did something: not the identity
    assert np.abs(got - np.clip(np.rint(tonemapped * 255), 0, 255)).max() > 20


def test_cpu_display_fallback_equals_gpu(render_to, stage):
    gpu, _ = render_to(stage, resolution="64x36")
    cpu, manifest = render_to(stage, resolution="64x36", overrides=["display.gpu=false"])
    assert manifest["stats"]["display"] == "ocio-cpu"
    assert np.abs(_read_png(gpu / "beauty.png") - _read_png(cpu / "beauty.png")).max() <= 1.0
