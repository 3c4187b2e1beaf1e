"""No blown-out or lost pixels: a mirror-smooth surface under a bright, small light stays finite
and within the documented HDR clamp through every pass, NaNs become 0 and are counted, and
nothing non-finite reaches bloom, the display or a file."""

import numpy as np
import pytest
from helpers.stages import FLOOR_VIEW, preview_material, write_stage
from OpenImageIO import ImageBuf

from usdrender.gpu.finite import HDR_MAX
from usdrender.output.images import channels_by_name, write_exr

pytestmark = pytest.mark.gl

RGB = ("R", "G", "B")
# a mirror floor seen from above, the light between camera and floor: its reflection is a
# highlight whose GGX peak (roughness 0.02) is far beyond half float's 65504
MIRROR = FLOOR_VIEW.replace("</Looks/Floor>", "</Looks/Mirror>") + '''
def SphereLight "Spark" {
    float inputs:intensity = 2000
    bool inputs:normalize = true
    float inputs:radius = 0.002
    double3 xformOp:translate = (0.3, 3, 0.2)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Scope "Looks" {''' + preview_material("Mirror", diffuseColor="(0.2, 0.2, 0.2)", metallic=1.0,
                                           roughness=0.02) + "}\n"


def _check_finite(out, names):
    for name in names:
        pixels = channels_by_name(out / f"{name}.exr", RGB)
        assert np.isfinite(pixels).all(), name
        assert pixels.max() <= HDR_MAX, name


def test_mirror_under_a_bright_small_light_stays_finite_and_clamped(render_to, stage_dir):
    out, manifest = render_to(write_stage(stage_dir, MIRROR), resolution="64x64",
                              overrides=["aovs=[lighting, ssr, bloom, transparent]"])
    _check_finite(out, ("beauty", "lighting", "transparent", "bloom"))
    lighting = channels_by_name(out / "lighting.exr", RGB)
    assert lighting.max() == HDR_MAX  # the highlight reached the clamp (it is not just dim)
    assert manifest["stats"]["nonfinite_pixels"] == 0  # clamped infinities are no NaNs
    # bloom spreads the clamped highlight, not an infinity: the frame is not blown out
    png = ImageBuf(str(out / "beauty.png")).get_pixels()[..., :3]
    assert np.median(png) < 0.8 and png.max() > 0.9


def test_forward_pipeline_clamps_too(render_to, stage_dir):
    out, _ = render_to(write_stage(stage_dir, MIRROR), resolution="48x48", pipeline="forward")
    _check_finite(out, ("beauty", "lighting"))


def test_nan_becomes_zero_and_is_counted(render_to, stage_dir):
    """A NaN the CPU cannot see (material values are checked there) comes from a float texture's
    pixels: emissive red NaN over the whole quad, which the lighting pass makes 0 and counts."""
    texels = np.zeros((4, 4, 3), np.float32)
    texels[..., 0] = np.nan
    write_exr(stage_dir / "nan.exr", texels, RGB, precision="float")
    body = '''
def Camera "Cam" {
    token projection = "orthographic"
    float horizontalAperture = 10
    float verticalAperture = 10
    double3 xformOp:translate = (0, 0, 5)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def DistantLight "Sun" {
    float inputs:intensity = 1
}
def Scope "Looks" {
    def Material "M" {
        token outputs:surface.connect = </Looks/M/Surface.outputs:surface>
        def Shader "Surface" {
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:emissiveColor.connect = </Looks/M/Tex.outputs:rgb>
            token outputs:surface
        }
        def Shader "Reader" {
            uniform token info:id = "UsdPrimvarReader_float2"
            string inputs:varname = "uv"
            float2 outputs:result
        }
        def Shader "Tex" {
            uniform token info:id = "UsdUVTexture"
            asset inputs:file = @./nan.exr@
            token inputs:sourceColorSpace = "raw"
            float2 inputs:st.connect = </Looks/M/Reader.outputs:result>
            float3 outputs:rgb
        }
    }
}
def Mesh "Quad" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
    texCoord2f[] primvars:uv = [(0, 0), (1, 0), (1, 1), (0, 1)] (interpolation = "vertex")
    uniform token subdivisionScheme = "none"
    rel material:binding = </Looks/M>
}
'''
    out, manifest = render_to(write_stage(stage_dir, body), resolution="32x32",
                              pipeline="deferred_basic")
    lighting = channels_by_name(out / "lighting.exr", RGB)
    covered = channels_by_name(out / "beauty.exr", ("A",))[..., 0] > 0
    assert np.isfinite(lighting).all() and covered.sum() > 100
    assert (lighting[covered][:, 0] == 0).all()  # the NaN red became 0
    assert manifest["stats"]["nonfinite_pixels"] == covered.sum()
