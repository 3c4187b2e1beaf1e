"""FXAA and SSAA against the analytic pixel coverage of a tilted square's edges."""

import numpy as np
import OpenImageIO as oiio
import pytest
from helpers.scenes_post import look_at_camera, materials
from helpers.stages import write_stage

pytestmark = pytest.mark.gl

SIZE = 64
ANGLE = np.radians(20.0)
HALF = 0.7  # the square's half side; the view's half width at z = 0 is 1.2

PIPELINE = """\
version: 1
ssaa: {ssaa}
passes:
  - gbuffer: {{}}
  - lighting: {{}}
  - tonemap: {{operator: none}}
  - display: {{}}
{fxaa}aovs: [lighting]
colour: {{view: Un-tone-mapped}}
"""


def _stage(folder):
    c, s = np.cos(ANGLE), np.sin(ANGLE)
    corners = [(c * x - s * y, s * x + c * y, 0.0) for x, y in
               ((-HALF, -HALF), (HALF, -HALF), (HALF, HALF), (-HALF, HALF))]
    pts = ", ".join(f"({x:.6f}, {y:.6f}, {z})" for x, y, z in corners)
    return write_stage(folder, look_at_camera((0, 0, 5), (0, 0, 0), focal=50, aperture=24,
                                              vertical_aperture=24)
                       + 'def DistantLight "Off" {\n    float inputs:intensity = 0\n}\n'
                       + materials(Glow={"diffuseColor": "(0, 0, 0)", "emissiveColor": "(0.5, 0.5, 0.5)"})
                       + f'''
def Mesh "Square" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [{pts}]
    rel material:binding = </Looks/Glow>
}}
''')


def coverage(size: int, sub: int = 16) -> np.ndarray:
    """Fraction of each pixel (top row first) inside the square, from sub x sub samples."""
    t = (np.arange(size * sub) + 0.5) / (size * sub)
    x = (t * 2 - 1) * 1.2
    y = (1 - t * 2) * 1.2
    X, Y = np.meshgrid(x, y)
    c, s = np.cos(-ANGLE), np.sin(-ANGLE)
    inside = (np.abs(c * X - s * Y) <= HALF) & (np.abs(s * X + c * Y) <= HALF)
    return inside.reshape(size, sub, size, sub).mean(axis=(1, 3))


def _render(render_to, stage_dir, ssaa=1, fxaa=False):
    path = stage_dir / f"aa_{ssaa}_{fxaa}.yaml"
    path.write_text(PIPELINE.format(ssaa=ssaa, fxaa="  - fxaa: {}\n" if fxaa else ""))
    out, manifest = render_to(_stage(stage_dir), pipeline=str(path), resolution=f"{SIZE}x{SIZE}")
    png = oiio.ImageInput.open(str(out / "beauty.png"))
    pixels = png.read_image(format="float")[..., 0].astype(np.float64)
    png.close()
    return pixels, manifest


def test_fxaa_and_ssaa_approach_the_true_coverage(render_to, stage_dir):
    aliased, _ = _render(render_to, stage_dir)
    fxaa, _ = _render(render_to, stage_dir, fxaa=True)
    ssaa, manifest = _render(render_to, stage_dir, ssaa=2)
    assert manifest["ssaa"] == 2 and manifest["resolution"] == [SIZE, SIZE]
    cov = coverage(SIZE)
    inside = aliased[cov == 1].mean()
    assert inside > 0.5 and aliased[cov == 0].max() == 0.0
    # the display image is the box-filtered one: coverage x the inside value, in display space
    reference = cov * inside
    edge = (cov > 0) & (cov < 1)
    errors = {name: np.abs(img - reference)[edge].mean()
              for name, img in (("none", aliased), ("fxaa", fxaa), ("ssaa", ssaa))}
    print("mean error on edge pixels:", {k: round(v, 4) for k, v in errors.items()})
    assert errors["fxaa"] < 0.5 * errors["none"]  # measured 0.37x
    assert errors["ssaa"] < 0.4 * errors["none"]  # measured 0.29x
    # FXAA leaves flat areas alone
    flat = np.ones_like(edge)
    for dy in (-2, -1, 0, 1, 2):
        for dx in (-2, -1, 0, 1, 2):
            flat &= ~np.roll(np.roll(edge, dy, 0), dx, 1)
    np.testing.assert_array_equal(fxaa[flat], aliased[flat])


@pytest.mark.parametrize("ssaa, message", [(0, "greater than or equal to 1"), (5, "less than or equal to 4")])
def test_ssaa_range_is_validated(tmp_path, ssaa, message):
    from usdrender.errors import InputError
    from usdrender.pipeline import load_pipeline

    path = tmp_path / "p.yaml"
    path.write_text(PIPELINE.format(ssaa=ssaa, fxaa=""))
    with pytest.raises(InputError) as info:
        load_pipeline(str(path))
    assert "p.yaml:2: ssaa: input should be " + message in str(info.value)
