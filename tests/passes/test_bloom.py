"""Bloom: energy kept by the normalized 13-tap / tent chain, a symmetric falling halo around a
bright spot, the bright pass threshold, and bloom added to the HDR image before tone mapping."""

import numpy as np
import pytest
from helpers.scenes_post import look_at_camera, materials
from helpers.stages import write_stage

from usdrender.output.images import channels_by_name

pytestmark = pytest.mark.gl

RGB = ("R", "G", "B")
SIZE = 128  # a power of two: the downsample grid is symmetric about the centre


def _spheres_stage(folder):
    """A bright emissive ball at the centre and a dim one off to the side, on black."""
    return write_stage(folder, look_at_camera((0, 0, 10), (0, 0, 0), focal=50, aperture=24,
                                              vertical_aperture=24)
                       + 'def DistantLight "Off" {\n    float inputs:intensity = 0\n}\n'
                       + materials(Hot={"diffuseColor": "(0, 0, 0)", "emissiveColor": "(40, 30, 20)"},
                                   Dim={"diffuseColor": "(0, 0, 0)", "emissiveColor": "(0.5, 0.5, 0.5)"})
                       + '''
def Sphere "Hot" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    double radius = 0.15
    rel material:binding = </Looks/Hot>
}
def Sphere "Dim" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    double radius = 0.4
    double3 xformOp:translate = (1.6, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
    rel material:binding = </Looks/Dim>
}
''')


def _render(render_to, stage, *overrides):
    out, _ = render_to(stage, resolution=f"{SIZE}x{SIZE}",
                       overrides=["aovs=[bloom, transparent]", "output.exr_precision=float",
                                  *overrides])
    return (channels_by_name(out / "bloom.exr", RGB), channels_by_name(out / "transparent.exr", RGB),
            channels_by_name(out / "beauty.exr", RGB))


def test_bloom_keeps_energy_and_spreads_symmetrically(render_to, stage_dir):
    stage = _spheres_stage(stage_dir)
    bloom, source, beauty = _render(render_to, stage, "bloom.intensity=0.5", "bloom.levels=5")
    # every filter is normalized and the sum of levels is divided by their count
    np.testing.assert_allclose(bloom.sum((0, 1)), source.sum((0, 1)), rtol=0.03)
    # added before tone mapping: beauty = HDR + intensity * bloom
    np.testing.assert_allclose(beauty, source + 0.5 * bloom, atol=2e-3 * source.max())
    red = bloom[..., 0]
    c = SIZE // 2
    # a halo centred on the hot ball: mirror-symmetric about the centre (the dim ball is
    # small against it) and falling off with distance
    hot_only, *_ = _render(render_to, stage, "bloom.threshold=5", "bloom.knee=0")
    halo = hot_only[..., 0]
    np.testing.assert_allclose(halo, halo[::-1, ::-1], atol=0.02 * halo.max())
    profile = halo[c, c:c + 40]
    assert (np.diff(profile) <= 1e-6 * halo.max()).all() and profile[-1] < 0.05 * profile[0]
    assert red[c, c + 20] > 1e-3 * red.max()  # it does reach out


def test_bright_pass_threshold(render_to, stage_dir):
    stage = _spheres_stage(stage_dir)
    full, source, _ = _render(render_to, stage)
    hot, _, _ = _render(render_to, stage, "bloom.threshold=5", "bloom.knee=0")
    none, _, beauty = _render(render_to, stage, "bloom.threshold=1000000")
    assert none.max() == 0.0
    np.testing.assert_allclose(beauty, source, atol=1e-6)
    # the dim ball (0.5 < threshold) no longer blooms: around it only the hot halo remains
    dim = (slice(56, 72), slice(92, 110))
    assert full[dim].mean() > 2 * hot[dim].mean()
    # the hard threshold (knee 0) scales each pixel by max(b - 5, 0) / b, b its brightest
    # channel. It runs on the bilinear taps of the first downsample (2x2 averages, as in
    # Jimenez 2014), so the ball's silhouette pixels, averaged with black, lose a little more.
    b = source.max(-1, keepdims=True)
    per_pixel = (np.maximum(b - 5, 0) / np.maximum(b, 1e-5) * source).sum((0, 1))
    ratio = hot.sum((0, 1)) / per_pixel
    assert ((ratio > 0.85) & (ratio <= 1.0)).all()
