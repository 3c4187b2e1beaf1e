"""MaterialX materials: surfaces with constant inputs against the equivalent UsdPreviewSurface,
image graphs (texcoord, place2d) against UsdUVTexture + UsdTransform2d, deferred against
forward, unsupported nodes, broken documents and missing node definitions, and .mtlx files."""

import numpy as np
import pytest
from helpers.stages import write_stage
from test_textures import SIZE, _albedo, _quadrants, _stage, _write_texture

from usdrender.errors import InputError
from usdrender.output.images import channels_by_name

pytestmark = pytest.mark.gl

SCENE = '''
def Camera "Cam" {
    float focalLength = 50
    float horizontalAperture = 24
    float verticalAperture = 24
    double3 xformOp:translate = (0, 0, 6)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def DistantLight "Key" {
    float inputs:intensity = 3
    bool inputs:normalize = true
    float3 xformOp:rotateXYZ = (-30, 40, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}
def Sphere "Ball" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    double radius = 1.2
    rel material:binding = </Looks/M>
}
'''


INT_INPUTS = ("alpha_mode", "useSpecularWorkflow")


def _inputs(values: dict) -> str:
    def declare(name, v):
        if isinstance(v, tuple):
            return f"color3f inputs:{name} = ({', '.join(str(c) for c in v)})"
        return f"{'int' if name in INT_INPUTS else 'float'} inputs:{name} = {v}"

    return "\n            ".join(declare(k, v) for k, v in values.items())


def _material(node_id: str, values: dict, output: str = "outputs:mtlx:surface", extra: str = "") -> str:
    out = "surface" if node_id == "UsdPreviewSurface" else "out"
    return f'''
def Scope "Looks" {{
    def Material "M" {{
        token {output}.connect = </Looks/M/Surface.outputs:{out}>
        def Shader "Surface" {{
            uniform token info:id = "{node_id}"
            {_inputs(values)}
            token outputs:{out}
        }}
        {extra}
    }}
}}
'''


def _textured_folder(parent, name: str):
    folder = parent / name
    folder.mkdir()
    _write_texture(folder)
    return folder


def _render(render_to, folder, body, **kwargs):
    folder.mkdir(exist_ok=True)
    out, manifest = render_to(write_stage(folder, SCENE + body), resolution="48x48",
                              pipeline="deferred_basic", **kwargs)
    return channels_by_name(out / "lighting.exr", ("R", "G", "B")), manifest


PREVIEW = {"diffuseColor": (0.48, 0.24, 0.16), "metallic": 0.3, "roughness": 0.4, "ior": 1.6,
           "clearcoat": 0.5, "clearcoatRoughness": 0.2, "emissiveColor": (0.05, 0.1, 0.15)}
SURFACES = {
    "ND_standard_surface_surfaceshader": {
        "base": 0.8, "base_color": (0.6, 0.3, 0.2), "metalness": 0.3, "specular_roughness": 0.4,
        "specular_IOR": 1.6, "coat": 0.5, "coat_roughness": 0.2, "emission": 0.5,
        "emission_color": (0.1, 0.2, 0.3)},
    "ND_open_pbr_surface_surfaceshader": {
        "base_weight": 0.8, "base_color": (0.6, 0.3, 0.2), "base_metalness": 0.3,
        "specular_roughness": 0.4, "specular_ior": 1.6, "coat_weight": 0.5, "coat_roughness": 0.2,
        "emission_luminance": 0.5, "emission_color": (0.1, 0.2, 0.3)},
    "ND_gltf_pbr_surfaceshader": {
        "base_color": (0.48, 0.24, 0.16), "metallic": 0.3, "roughness": 0.4, "ior": 1.6,
        "clearcoat": 0.5, "clearcoat_roughness": 0.2, "emissive": (0.1, 0.2, 0.3),
        "emissive_strength": 0.5},
    "ND_UsdPreviewSurface_surfaceshader": PREVIEW,
}


@pytest.mark.parametrize("node_id", list(SURFACES), ids=lambda n: n[3:-len("_surfaceshader")])
def test_constant_surface_matches_the_equivalent_preview_surface(render_to, stage_dir, node_id):
    ours, manifest = _render(render_to, stage_dir / "mtlx", _material(node_id, SURFACES[node_id]))
    assert not [w for w in manifest["warnings"] if "MaterialX" in w]
    reference, _ = _render(render_to, stage_dir / "preview",
                           _material("UsdPreviewSurface", PREVIEW, "outputs:surface"))
    assert reference.max() > 0.3
    np.testing.assert_allclose(ours, reference, atol=1e-2)


GRAPH_NODES = '''
        def Shader "Coord" {
            uniform token info:id = "ND_texcoord_vector2"
            float2 outputs:out
        }
        def Shader "Place" {
            uniform token info:id = "ND_place2d_vector2"
            float2 inputs:texcoord.connect = </Looks/M/Coord.outputs:out>
            float2 inputs:scale = (2, 2)
            float inputs:rotate = 30
            float2 inputs:offset = (0.1, 0.2)
            float2 outputs:out
        }
        def Shader "Image" {
            uniform token info:id = "ND_image_color3"
            asset inputs:file = @./tex.png@ (
                colorSpace = "srgb_texture"
            )
            float2 inputs:texcoord.connect = </Looks/M/Place.outputs:out>
            color3f outputs:out
        }
'''


def _image_graph_stage(folder, base_colour_source="</Looks/M/Image.outputs:out>", nodes=GRAPH_NODES,
                       extra_input=""):
    """The quad of test_textures, its material a standard_surface reading the image graph."""
    stage = _stage(folder)
    text = stage.read_text()
    start = text.index('def Scope "Looks"')
    end = text.index('def Mesh "Quad"')
    looks = f'''def Scope "Looks" {{
    def Material "M" {{
        token outputs:mtlx:surface.connect = </Looks/M/Surface.outputs:out>
        def Shader "Surface" {{
            uniform token info:id = "ND_standard_surface_surfaceshader"
            color3f inputs:base_color.connect = {base_colour_source}
            {extra_input}
            float inputs:base = 1
            token outputs:out
        }}
{nodes}
    }}
}}
'''
    # MaterialX texcoord index 0 reads the primvar st, as in Storm
    stage.write_text(text[:start] + looks + text[end:].replace("primvars:uv", "primvars:st"))
    return stage


def test_image_graph_with_place2d_matches_uv_texture_with_transform2d(render_to, stage_dir):
    _write_texture(stage_dir)
    ours, manifest = _albedo(render_to, _image_graph_stage(stage_dir))
    assert not [w for w in manifest["warnings"] if "MaterialX" in w]
    # place2d: ((st - pivot) / scale) rotated clockwise by rotate, minus offset; UsdTransform2d:
    # st * scale rotated counter-clockwise, plus translation, so the same mapping is this
    ref_dir = _textured_folder(stage_dir, "ref")
    transform = '''
        def Shader "Transform" {
            uniform token info:id = "UsdTransform2d"
            float2 inputs:in.connect = </Looks/M/Reader.outputs:result>
            float2 inputs:scale = (0.5, 0.5)
            float inputs:rotation = -30
            float2 inputs:translation = (-0.1, -0.2)
            float2 outputs:result
        }'''
    reference, _ = _albedo(render_to, _stage(
        ref_dir, 'token inputs:wrapS = "repeat"\n            token inputs:wrapT = "repeat"\n'
                 '            token inputs:sourceColorSpace = "sRGB"', extra_nodes=transform,
        st_source="</Looks/M/Transform.outputs:result>"))
    assert np.abs(reference - reference.mean((0, 1))).max() > 0.1  # a pattern, not a flat colour
    # standard_surface's default coat is 0 and subsurface 0: the albedo is base * base_color
    np.testing.assert_allclose(ours, reference, atol=2e-3)


def test_graph_material_deferred_equals_forward(render_to, stage_dir):
    _write_texture(stage_dir)
    stage = _image_graph_stage(stage_dir, extra_input='float inputs:specular_roughness = 0.3')
    # every pixel's own loop, as forward's fragments
    deferred, _ = render_to(stage, resolution=f"{SIZE}x{SIZE}", pipeline="deferred_basic",
                            overrides=["lighting.shading_rate=full"])
    forward, _ = render_to(stage, resolution=f"{SIZE}x{SIZE}", pipeline="forward")
    a = channels_by_name(deferred / "lighting.exr", ("R", "G", "B"))
    b = channels_by_name(forward / "lighting.exr", ("R", "G", "B"))
    assert a.max() > 0.1
    np.testing.assert_allclose(a, b, atol=1e-3 * a.max())


def test_unsupported_node_warns_and_its_input_value_is_used(render_to, stage_dir):
    noise = '''
        def Shader "Noise" {
            uniform token info:id = "ND_noise2d_color3"
            color3f outputs:out
        }'''
    stage = _image_graph_stage(stage_dir, "</Looks/M/Noise.outputs:out>", noise,
                               "color3f inputs:base_color = (0.2, 0.4, 0.6)")
    img, manifest = _albedo(render_to, stage)
    warned = [w for w in manifest["warnings"] if "/Looks/M/Noise" in w]
    assert len(warned) == 1 and "/Looks/M" in warned[0] and "noise2d" in warned[0]
    np.testing.assert_allclose(_quadrants(img)["tl"], [0.2, 0.4, 0.6], atol=2e-3)


def test_missing_node_definition_falls_back_to_the_preview_surface(render_to, stage_dir):
    body = '''
def Scope "Looks" {
    def Material "M" {
        token outputs:mtlx:surface.connect = </Looks/M/Broken.outputs:out>
        token outputs:surface.connect = </Looks/M/Preview.outputs:surface>
        def Shader "Broken" {
            uniform token info:id = "ND_no_such_surface"
            token outputs:out
        }
        def Shader "Preview" {
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor = (0.1, 0.7, 0.2)
            token outputs:surface
        }
    }
}
'''
    out, manifest = render_to(write_stage(stage_dir, SCENE + body), resolution="32x32",
                              pipeline="deferred_basic")
    warned = [w for w in manifest["warnings"] if "ND_no_such_surface" in w]
    assert len(warned) == 1 and warned[0].startswith("/Looks/M:") and "UsdPreviewSurface" in warned[0]
    albedo = channels_by_name(out / "albedo.exr", ("R", "G", "B"))
    np.testing.assert_allclose(albedo[16, 16], [0.1, 0.7, 0.2], atol=1e-3)
    with pytest.raises(InputError, match="ND_no_such_surface"):
        render_to(write_stage(stage_dir, SCENE + body), resolution="32x32", strict=True)


MTLX = '''<?xml version="1.0"?>
<materialx version="1.38" colorspace="lin_rec709">
  <nodegraph name="NG">
    <image name="albedo" type="color3">
      <input name="file" type="filename" value="tex.png" colorspace="srgb_texture" />
    </image>
    <output name="base_color_out" type="color3" nodename="albedo" />
  </nodegraph>
  <standard_surface name="SR" type="surfaceshader">
    <input name="base_color" type="color3" nodegraph="NG" output="base_color_out" />
    <input name="specular_roughness" type="float" value="0.35" />
  </standard_surface>
  <surfacematerial name="Mat" type="material">
    <input name="surfaceshader" type="surfaceshader" nodename="SR" />
  </surfacematerial>
</materialx>
'''


def _mtlx_stage(folder, document: str = MTLX):
    (folder / "look.mtlx").write_text(document)
    stage = _stage(folder)
    text = stage.read_text()
    start = text.index('def Scope "Looks"')
    end = text.index('def Mesh "Quad"')
    looks = 'def Scope "Looks" (\n    references = @./look.mtlx@</MaterialX/Materials>\n) {\n}\n'
    stage.write_text(text[:start] + looks + text[end:].replace("</Looks/M>", "</Looks/Mat>").replace(
        "primvars:uv", "primvars:st"))
    return stage


def test_mtlx_file_referenced_from_usd_renders_as_its_usd_twin(render_to, stage_dir):
    _write_texture(stage_dir)
    ours, manifest = _albedo(render_to, _mtlx_stage(stage_dir))
    assert not [w for w in manifest["warnings"] if "mtlx" in w or "composition" in w]
    twin_dir = _textured_folder(stage_dir, "twin")
    image = '''
        def Shader "Image" {
            uniform token info:id = "ND_image_color3"
            asset inputs:file = @./tex.png@ (
                colorSpace = "srgb_texture"
            )
            color3f outputs:out
        }
'''
    reference, _ = _albedo(render_to, _image_graph_stage(twin_dir, nodes=image))
    assert _quadrants(reference)["tl"][0] > 0.15
    np.testing.assert_allclose(ours, reference, atol=1e-3)
    out, _ = render_to(_mtlx_stage(stage_dir), resolution=f"{SIZE}x{SIZE}")
    rough = channels_by_name(out / "material.exr", ("roughness",))
    assert rough[SIZE // 2, SIZE // 2, 0] == pytest.approx(0.35, abs=2e-3)


def test_usd_diagnostics_about_a_read_mtlx_file_are_not_warnings(stage_dir, tmp_path):
    """usd-core reports the .mtlx reference it cannot open on stderr; usdrender reads the
    document itself, so from the command line (where USD's diagnostics become warnings) the
    render neither repeats that report nor fails --strict."""
    import json
    import subprocess
    import sys

    _write_texture(stage_dir)
    out = tmp_path / "out"
    result = subprocess.run([sys.executable, "-m", "usdrender", "render", str(_mtlx_stage(stage_dir)),
                             "-o", str(out), "--res", "16x16", "-p", "deferred_basic", "--strict"],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    warnings = json.loads((out / "render.json").read_text())["warnings"]
    assert not [w for w in warnings if "mtlx" in w], warnings
    info = subprocess.run([sys.executable, "-m", "usdrender", "info", str(_mtlx_stage(stage_dir)),
                           "--json"], capture_output=True, text=True, timeout=300)
    assert info.returncode == 0 and "Warning: in" not in info.stderr, info.stderr
    assert not [w for w in json.loads(info.stdout)["skipped"] if "mtlx" in w]


def test_mtlx_file_that_does_not_parse_warns_and_falls_back(render_to, stage_dir):
    _write_texture(stage_dir)
    stage = _mtlx_stage(stage_dir, "<materialx version='1.38'><nodegraph name='NG'>")
    img, manifest = _albedo(render_to, stage)
    warned = [w for w in manifest["warnings"] if "look.mtlx" in w]
    assert len(warned) == 1 and "does not parse" in warned[0] and "/Looks" in warned[0]
    np.testing.assert_allclose(_quadrants(img)["tl"], [0.5, 0.5, 0.5], atol=1e-3)  # displayColor
    with pytest.raises(InputError, match="does not parse"):
        _albedo(render_to, stage, strict=True)


def test_graph_driven_opacity_is_drawn_transparent(render_to, stage_dir):
    _write_texture(stage_dir)
    nodes = GRAPH_NODES + '''
        def Shader "Alpha" {
            uniform token info:id = "ND_extract_color3"
            color3f inputs:in.connect = </Looks/M/Image.outputs:out>
            int inputs:index = 1
            float outputs:out
        }'''
    stage = _image_graph_stage(stage_dir, nodes=nodes, extra_input=(
        "color3f inputs:opacity = (0.5, 0.5, 0.5)\n            float inputs:transmission.connect = "
        "</Looks/M/Alpha.outputs:out>"))
    out, manifest = render_to(stage, resolution=f"{SIZE}x{SIZE}")
    assert manifest["stats"]["transparent_objects"] == 1
    assert channels_by_name(out / "albedo.exr", ("A",)).max() == 0  # not in the G-buffer


@pytest.mark.assets
def test_chess_set_renders_with_its_textures_and_colours(render_to, tmp_path):
    """The usd-wg OpenChessSet (standard_surface in .mtlx files with image graphs), seen from
    above the board: the squares alternate light and dark, black pieces are dark and the board
    is no longer the grey fallback."""
    from helpers.assets import SHARED_ASSETS

    chess = SHARED_ASSETS / "usd-wg" / "OpenChessSet" / "chess_set.usda"
    wrapper = tmp_path / "chess_from_above.usda"
    wrapper.write_text(f'''#usda 1.0
(
    subLayers = [@{chess}@]
    upAxis = "Y"
)
def Camera "Above" {{
    float focalLength = 35
    float2 clippingRange = (0.01, 10)
    double3 xformOp:translate = (0, 0.75, 0.35)
    float xformOp:rotateX = -62
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateX"]
}}
''')
    out, manifest = render_to(wrapper, resolution="96x64", pipeline="deferred_basic")
    assert not [w for w in manifest["warnings"] if "MaterialX" in w or "mtlx" in w]
    albedo = channels_by_name(out / "albedo.exr", ("R", "G", "B", "A"))
    covered = albedo[..., 3] > 0.5
    assert covered.mean() > 0.5
    rgb = albedo[..., :3][covered]
    lum = rgb @ np.array([0.2126, 0.7152, 0.0722])
    # the board's squares and the pieces: dark and light (linear albedo of sRGB textures), not
    # the 0.5 grey of displayColor
    dark, light = np.percentile(lum, 10), np.percentile(lum, 90)
    assert dark < 0.08 and light > 0.15 and light > 3 * dark
    assert (np.abs(rgb - 0.5).max(axis=1) < 0.02).mean() < 0.01
