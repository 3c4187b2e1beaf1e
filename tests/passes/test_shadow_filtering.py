"""Shadow filtering (shaders/common/shadows.glsl): since its taps lie on a lattice fixed in the
map (issue 22's banded penumbrae), `quality: fast` and `quality: reference` filter alike, and
the filter still gives exactly 1.0 where nothing is near (the blocker search found nothing)
and exactly 0.0 in an umbra, with penumbrae between."""

import numpy as np
import pytest
from helpers.stages import FLOOR_VIEW, light_prim, preview_material, write_stage

from usdrender.output.images import channels_by_name

pytestmark = pytest.mark.gl

LOOKS = 'def Scope "Looks" {' + preview_material("Floor", diffuseColor="(0.5, 0.5, 0.5)") + "}\n"
BALL = '''
def Sphere "Ball" {
    double radius = 0.45
    double3 xformOp:translate = (0.2, 0.8, -0.1)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
'''
# a soft sun (cascades) and a sphere light of some size (a cube map): wide penumbrae, umbrae
LIGHTS = (light_prim("DistantLight", "Sun", "    float inputs:intensity = 3\n"
                     "    float inputs:angle = 4", rotate=(-60.0, -70.0, 0.0))
          + light_prim("SphereLight", "Bulb", "    float inputs:intensity = 500\n"
                       "    float inputs:radius = 0.12", translate=(-0.9, 2.2, 0.4)))
def _shadow_aov(render_to, stage, quality: str = "fast") -> np.ndarray:
    """(H, W, 2): the sun's and the bulb's lit fractions."""
    out, _ = render_to(stage, pipeline="deferred_basic", resolution="64x64",
                       overrides=["aovs=[shadow, position]", "lighting.cutoff=1e-6",
                                  "lighting.shadows.aov_lights=[/Sun, /Bulb]",
                                  f"lighting.quality={quality}"])
    return channels_by_name(out / "shadow.exr", ("Sun", "Bulb"))


def test_both_qualities_filter_alike_exact_where_lit_or_hidden(render_to, stage_dir):
    stage = write_stage(stage_dir, FLOOR_VIEW + LOOKS + BALL + LIGHTS)
    fast = _shadow_aov(render_to, stage)
    reference = _shadow_aov(render_to, stage, "reference")
    np.testing.assert_array_equal(fast, reference)  # one filter: the lattice's
    for k in range(2):
        r = reference[..., k]
        lit, hidden = r == 1.0, r == 0.0
        penumbra = (r > 0.02) & (r < 0.98)
        assert lit.sum() > 1000 and hidden.sum() > 20 and penumbra.sum() > 40, k
