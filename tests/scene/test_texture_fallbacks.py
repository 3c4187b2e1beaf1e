"""UsdUVTexture's fallback where no image is read (no file, an empty one, one that cannot be
read): every output takes its channel of the fallback, as the UsdPreviewSurface specification
says, with a warning (and --strict's error) only for the file that cannot be read; and
UsdPrimvarReader fallbacks of the float4 and float3-typed readers."""

from __future__ import annotations

import numpy as np
import pytest
from helpers.cli import invoke
from helpers.stages import ortho_camera, write_stage

from usdrender import log
from usdrender.output.images import channels_by_name
from usdrender.scene import extract_scene, open_stage, resolve_time

FALLBACK = (0.2, 0.4, 0.6, 0.8)
FILES = {"no file": "", "empty": "asset inputs:file = @@",
         "unreadable": "asset inputs:file = @./broken.png@"}
CAMERA = ortho_camera(20)


def _stage(folder, file_line: str, channel: str, fallback: str = "float4 inputs:fallback = "
           f"{FALLBACK}", diffuse: str = "(1, 0, 0)"):
    """Roughness from output ``channel`` (diffuseColor too for rgb) of a UsdUVTexture."""
    (folder / "broken.png").write_bytes(b"not an image at all")
    target = "diffuseColor" if channel == "rgb" else "roughness"
    kind = "float3" if channel == "rgb" else "float"
    input_type = "color3f" if channel == "rgb" else "float"
    return write_stage(folder, CAMERA + f'''
def Scope "Looks" {{
    def Material "M" {{
        token outputs:surface.connect = </Looks/M/Surface.outputs:surface>
        def Shader "Surface" {{
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor = {diffuse}
            float inputs:roughness = 0.9
            {input_type} inputs:{target}.connect = </Looks/M/Tex.outputs:{channel}>
            token outputs:surface
        }}
        def Shader "Tex" {{
            uniform token info:id = "UsdUVTexture"
            {file_line}
            {fallback}
            {kind} outputs:{channel}
        }}
    }}
}}
def Mesh "Quad" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
    uniform token subdivisionScheme = "none"
    rel material:binding = </Looks/M>
}}
''')


def _material(stage_path):
    stage = open_stage(str(stage_path))
    scene = extract_scene(stage, resolve_time(stage, None))
    return next(m for m in scene.materials if m.path == "/Looks/M")


@pytest.mark.parametrize("case", list(FILES))
@pytest.mark.parametrize("channel", ["r", "g", "b", "a", "rgb"])
def test_every_output_takes_its_channel_of_the_fallback(stage_dir, case, channel):
    log.begin_render()
    material = _material(_stage(stage_dir, FILES[case], channel))
    if channel == "rgb":
        assert material.diffuse_color == pytest.approx(FALLBACK[:3])
    else:
        assert material.roughness == pytest.approx(FALLBACK["rgba".index(channel)])
    assert not material.textures
    warned = [w for w in log.bad_input_warnings() if "/Looks/M" in w]
    if case == "unreadable":  # a file named and not read is the stage's fault: said once
        (warning,) = warned
        assert "broken.png" in warning and "cannot read it" in warning
    else:  # no file is the specification's way of asking for the fallback
        assert not [w for w in log.given_warnings() if "/Looks/M" in w]


def test_a_float3_fallback_keeps_the_default_alpha_and_a_single_channel_fills_a_colour(stage_dir):
    body = _stage(stage_dir, "", "a", fallback="float3 inputs:fallback = (0, 0, 1)")
    assert _material(body).roughness == 1.0  # (0, 0, 1) and the default's a, 1
    default = _stage(stage_dir, "", "rgb", fallback="")
    assert _material(default).diffuse_color == (0.0, 0.0, 0.0)  # (0, 0, 0, 1): the spec's default


@pytest.mark.gl
def test_a_texture_without_a_file_draws_its_fallback_not_the_inputs_value(render_to, stage_dir):
    """As OpenUSD's testPreviewSurfaceTextureNoFile: diffuseColor (1, 0, 0) connected to a
    UsdUVTexture with no file and a float3 fallback (0, 0, 1) is blue, as in Storm."""
    stage = _stage(stage_dir, "", "rgb", fallback="float3 inputs:fallback = (0, 0, 1)")
    out, manifest = render_to(stage, resolution="16x16", pipeline="deferred_basic")
    albedo = channels_by_name(out / "albedo.exr", ("R", "G", "B"))
    np.testing.assert_allclose(albedo[4:12, 4:12], np.broadcast_to((0, 0, 1), (8, 8, 3)), atol=2e-3)
    assert not [w for w in manifest["warnings"] if "/Looks/M" in w], manifest["warnings"]


@pytest.mark.gl
def test_strict_stops_on_an_unreadable_texture_but_not_on_a_missing_file(stage_dir):
    (stage_dir / "a").mkdir()
    (stage_dir / "b").mkdir()
    broken = _stage(stage_dir / "a", FILES["unreadable"], "rgb")
    result = invoke("render", broken, "-o", stage_dir / "out", "--res", "8x8", "--strict")
    assert result.returncode == 2
    (line,) = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert line.startswith("error: --strict: /Looks/M: texture ./broken.png for diffuseColor: "
                           "cannot read it"), line
    # the render did not go on with the fallback: the message says so only as what would be done
    assert "fallback" not in line.partition("without --strict")[0], line
    assert not (stage_dir / "out").exists()
    without = _stage(stage_dir / "b", FILES["no file"], "rgb")
    result = invoke("render", without, "-o", stage_dir / "out2", "--res", "8x8", "--strict",
                    "-p", "forward")
    assert result.returncode == 0, result.stderr
    assert "/Looks/M" not in result.stderr, result.stderr


PRIMVAR_READERS = '''
def Scope "Looks" {
    def Material "M" {
        token outputs:surface.connect = </Looks/M/Surface.outputs:surface>
        def Shader "Surface" {
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor = (1, 0, 0)
            color3f inputs:diffuseColor.connect = </Looks/M/Colour.outputs:result>
            color3f inputs:emissiveColor.connect = </Looks/M/Glow.outputs:result>
            token outputs:surface
        }
        def Shader "Colour" {
            uniform token info:id = "UsdPrimvarReader_float4"
            string inputs:varname = "tint"
            float4 inputs:fallback = (0.1, 0.2, 0.3, 0.4)
            float4 outputs:result
        }
        def Shader "Glow" {
            uniform token info:id = "UsdPrimvarReader_vector"
            string inputs:varname = "glow"
            vector3f inputs:fallback = (0.5, 0.25, 0.125)
            vector3f outputs:result
        }
    }
}
def Mesh "Quad" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
    uniform token subdivisionScheme = "none"
    rel material:binding = </Looks/M>
}
'''


def test_float4_and_vector_readers_give_their_fallback_where_the_primvar_is_missing(stage_dir):
    log.begin_render()
    material = _material(write_stage(stage_dir, CAMERA + PRIMVAR_READERS))
    assert material.diffuse_color == pytest.approx((0.1, 0.2, 0.3))  # the reader's rgb
    assert material.emissive_color == pytest.approx((0.5, 0.25, 0.125))
    assert material.rgb_inputs == ("diffuseColor",)  # one float3 primvar per material
    stage = open_stage(str(stage_dir / "stage.usda"))
    mesh = extract_scene(stage, resolve_time(stage, None)).meshes[0]
    np.testing.assert_allclose(mesh.colors[:, :3], np.broadcast_to((0.1, 0.2, 0.3), (4, 3)))
