"""UsdUVTexture networks: orientation, colour spaces, scale/bias, UsdTransform2d, wraps,
missing files, normal maps, usdz packages, and deferred against forward with textures."""

import numpy as np
import OpenImageIO as oiio
import pytest
from helpers.stages import write_stage

from usdrender.output.images import channels_by_name

pytestmark = pytest.mark.gl

# four 16x16 blocks, rows top first: top-left red, top-right green / bottom-left blue, grey
BLOCKS = np.array([[[128, 0, 0], [0, 128, 0]], [[0, 0, 128], [128, 128, 128]]], np.uint8)
TEXELS = np.repeat(np.repeat(BLOCKS, 16, axis=0), 16, axis=1)
SIZE = 64


def srgb_decode(v):
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def _write_texture(folder, name="tex.png", texels=TEXELS, fmt="uint8"):
    """Write ``texels`` as an image file (any format OpenImageIO writes, by the name's extension)."""
    path = folder / name
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(texels.shape[1], texels.shape[0], texels.shape[2], fmt))
    out.write_image(np.ascontiguousarray(texels))
    out.close()
    return path


def _stage(folder, texture_inputs="", st_range=(0, 1), extra_nodes="", st_source=None,
           file="@./tex.png@", normal_map=""):
    lo, hi = st_range
    st = st_source or "</Looks/M/Reader.outputs:result>"
    body = f'''
def Camera "Cam" {{
    token projection = "orthographic"
    float horizontalAperture = 20
    float verticalAperture = 20
    double3 xformOp:translate = (0, 0, 5)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
def Scope "Looks" {{
    def Material "M" {{
        token outputs:surface.connect = </Looks/M/Surface.outputs:surface>
        def Shader "Surface" {{
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor.connect = </Looks/M/Tex.outputs:rgb>
            {normal_map}
            token outputs:surface
        }}
        def Shader "Reader" {{
            uniform token info:id = "UsdPrimvarReader_float2"
            string inputs:varname = "uv"
            float2 outputs:result
        }}
        def Shader "Tex" {{
            uniform token info:id = "UsdUVTexture"
            asset inputs:file = {file}
            float2 inputs:st.connect = {st}
            float4 inputs:fallback = (0.25, 0.5, 0.75, 1)
            {texture_inputs}
            float3 outputs:rgb
            float3 outputs:r
        }}
        {extra_nodes}
    }}
}}
def Mesh "Quad" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
    texCoord2f[] primvars:uv = [({lo}, {lo}), ({hi}, {lo}), ({hi}, {hi}), ({lo}, {hi})] (
        interpolation = "vertex"
    )
    uniform token subdivisionScheme = "none"
    rel material:binding = </Looks/M>
}}
'''
    return write_stage(folder, body)


def _albedo(render_to, stage, **kwargs):
    out, manifest = render_to(stage, resolution=f"{SIZE}x{SIZE}", **kwargs)
    return channels_by_name(out / "albedo.exr", ("R", "G", "B")), manifest


def _quadrants(img):
    """Mean colour of the middle of each quarter of the quad, which fills the view (a 2-unit
    quad under a 20 mm = 2-unit orthographic aperture)."""
    q = SIZE // 4
    a, b, c = q - 8, SIZE // 2, SIZE - q + 8
    m = 3
    return {"tl": img[a + m:b - m, a + m:b - m].mean((0, 1)),
            "tr": img[a + m:b - m, b + m:c - m].mean((0, 1)),
            "bl": img[b + m:c - m, a + m:b - m].mean((0, 1)),
            "br": img[b + m:c - m, b + m:c - m].mean((0, 1))}


@pytest.mark.parametrize("space, decode", [("sRGB", True), ("raw", False), ("auto", True)])
def test_orientation_and_colour_space(render_to, stage_dir, space, decode):
    _write_texture(stage_dir)
    stage = _stage(stage_dir, f'token inputs:sourceColorSpace = "{space}"')
    img, _ = _albedo(render_to, stage)
    v = srgb_decode(128 / 255) if decode else 128 / 255
    got = _quadrants(img)
    # st (0, 0) is the image's bottom-left: the texture appears upright on the quad
    np.testing.assert_allclose(got["tl"], [v, 0, 0], atol=0.01)
    np.testing.assert_allclose(got["tr"], [0, v, 0], atol=0.01)
    np.testing.assert_allclose(got["bl"], [0, 0, v], atol=0.01)
    np.testing.assert_allclose(got["br"], [v, v, v], atol=0.01)


def test_scale_and_bias(render_to, stage_dir):
    _write_texture(stage_dir)
    stage = _stage(stage_dir, 'token inputs:sourceColorSpace = "raw"\n'
                              '            float4 inputs:scale = (2, 1, 0.5, 1)\n'
                              '            float4 inputs:bias = (-0.5, 0.1, 0.2, 0)')
    got = _quadrants(_albedo(render_to, stage)[0])
    v = 128 / 255
    np.testing.assert_allclose(got["br"], [2 * v - 0.5, v + 0.1, 0.5 * v + 0.2], atol=0.01)
    np.testing.assert_allclose(got["tl"], [2 * v - 0.5, 0.1, 0.2], atol=0.01)


def test_transform2d_rotates_counter_clockwise(render_to, stage_dir):
    _write_texture(stage_dir)
    node = '''def Shader "Xf" {
            uniform token info:id = "UsdTransform2d"
            float2 inputs:in.connect = </Looks/M/Reader.outputs:result>
            float inputs:rotation = 90
            float2 inputs:translation = (1, 0)
            float2 outputs:result
        }'''
    stage = _stage(stage_dir, 'token inputs:sourceColorSpace = "raw"', extra_nodes=node,
                   st_source="</Looks/M/Xf.outputs:result>")
    got = _quadrants(_albedo(render_to, stage)[0])
    v = 128 / 255
    # st' = R(90) st + (1, 0) = (1 - t, s): the quad's top-left (s 0, t 1) samples st' (0, 0)
    np.testing.assert_allclose(got["tl"], [0, 0, v], atol=0.01)  # image bottom-left
    np.testing.assert_allclose(got["br"], [0, v, 0], atol=0.01)  # image top-right


def _wrapped(x: float, mode: str) -> float | None:
    if mode == "black":
        return x if 0 <= x <= 1 else None
    if mode == "clamp":
        return min(max(x, 0.0), 1.0)
    if mode == "repeat":
        return x % 1.0
    return 1.0 - abs(x % 2.0 - 1.0)  # mirror


@pytest.mark.parametrize("wrap", ["black", "clamp", "repeat", "mirror"])
def test_wrap_modes(render_to, stage_dir, wrap):
    _write_texture(stage_dir)
    stage = _stage(stage_dir, f'token inputs:sourceColorSpace = "raw"\n'
                              f'            token inputs:wrapS = "{wrap}"\n'
                              f'            token inputs:wrapT = "{wrap}"', st_range=(-1, 2))
    img = _albedo(render_to, stage)[0]
    blocks = BLOCKS / 255.0
    checked = 0
    # the quad fills the view: st runs from -1 to 2 over 64 pixels; sample away from edges
    for s_ in (-0.8, -0.3, 0.3, 0.8, 1.3, 1.8):
        for t_ in (-0.8, -0.3, 0.3, 0.8, 1.3, 1.8):
            x = int((s_ + 1) / 3 * SIZE)
            y = int((2 - t_) / 3 * SIZE)
            ws, wt = _wrapped(s_, wrap), _wrapped(t_, wrap)
            expected = [0, 0, 0] if ws is None or wt is None else \
                blocks[0 if wt >= 0.5 else 1, 0 if ws < 0.5 else 1]
            np.testing.assert_allclose(img[y, x], expected, atol=0.02,
                                       err_msg=f"{wrap} at st ({s_}, {t_})")
            checked += 1
    assert checked == 36


def test_missing_texture_uses_fallback_with_warning(render_to, stage_dir):
    stage = _stage(stage_dir, file="@./nope.png@")
    img, manifest = _albedo(render_to, stage)
    warning = next(w for w in manifest["warnings"] if "nope.png" in w)
    assert "/Looks/M" in warning and "diffuseColor" in warning
    np.testing.assert_allclose(_quadrants(img)["tl"], [0.25, 0.5, 0.75], atol=0.01)


def test_textures_are_read_once(render_to, stage_dir, monkeypatch):
    from usdrender.scene import texture_files

    _write_texture(stage_dir)
    reads = []
    real = texture_files.TextureFiles._read

    def counting(self, path):
        reads.append(path)
        return real(self, path)

    monkeypatch.setattr(texture_files.TextureFiles, "_read", counting)
    render_to(_stage(stage_dir), resolution="16x16", frames="1:3")
    assert len(reads) == 1


def test_normal_map_tilts_normals_and_deferred_matches_forward(render_to, stage_dir):
    # a constant normal map tilted towards +u: n = (0.6, 0, 0.8)
    nm = np.full((2, 2, 3), [round((0.6 + 1) / 2 * 255), 128, round((0.8 + 1) / 2 * 255)], np.uint8)
    _write_texture(stage_dir, "normal.png", nm)
    _write_texture(stage_dir)
    normal = '''normal3f inputs:normal.connect = </Looks/M/Nrm.outputs:rgb>'''
    node = '''def Shader "Nrm" {
            uniform token info:id = "UsdUVTexture"
            asset inputs:file = @./normal.png@
            float2 inputs:st.connect = </Looks/M/Reader.outputs:result>
            token inputs:sourceColorSpace = "raw"
            float4 inputs:scale = (2, 2, 2, 1)
            float4 inputs:bias = (-1, -1, -1, 0)
            float3 outputs:rgb
        }'''
    stage = _stage(stage_dir, extra_nodes=node, normal_map=normal)
    # every pixel's own loop, as forward's fragments
    out, _ = render_to(stage, pipeline="deferred_basic", resolution=f"{SIZE}x{SIZE}", headlight=True,
                       overrides=["lighting.shading_rate=full"])
    n = channels_by_name(out / "normal.exr", ("N.x", "N.y", "N.z"))[28:36, 28:36].mean((0, 1))
    np.testing.assert_allclose(n, [0.6, 0.0, 0.8], atol=0.02)
    fwd, _ = render_to(stage, pipeline="forward", resolution=f"{SIZE}x{SIZE}", headlight=True)
    a = channels_by_name(out / "beauty.exr", ("R", "G", "B"))
    b = channels_by_name(fwd / "beauty.exr", ("R", "G", "B"))
    assert a.max() > 0.05 and np.abs(a - b).max() < 1e-3 * a.max()


def test_texture_inside_usdz(render_to, stage_dir):
    from pxr import UsdUtils

    _write_texture(stage_dir)
    src = _stage(stage_dir, 'token inputs:sourceColorSpace = "raw"')
    usdz = stage_dir / "pkg.usdz"
    assert UsdUtils.CreateNewUsdzPackage(str(src), str(usdz))
    (stage_dir / "tex.png").unlink()  # only the copy inside the package remains
    got = _quadrants(_albedo(render_to, usdz)[0])
    np.testing.assert_allclose(got["tr"], [0, 128 / 255, 0], atol=0.01)


def test_material_connection_cycle_is_skipped_with_warning(render_to, stage_dir):
    body = '''
def Material "Loop" {
    color3f inputs:a.connect = </Loop.inputs:b>
    color3f inputs:b.connect = </Loop.inputs:a>
    token outputs:surface.connect = </Loop/S.outputs:surface>
    def Shader "S" {
        uniform token info:id = "UsdPreviewSurface"
        color3f inputs:diffuseColor.connect = </Loop.inputs:a>
        token outputs:surface
    }
}
def Cube "C" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    rel material:binding = </Loop>
}
'''
    out, manifest = render_to(write_stage(stage_dir, body), resolution="16x16")
    assert any("/Loop: input diffuseColor has a connection cycle" in w for w in manifest["warnings"])
    assert manifest["scene"]["materials"] == 0  # the cube falls back to displayColor


def test_udim_tiles(render_to, stage_dir):
    for tile, colour in ((1001, [200, 0, 0]), (1002, [0, 200, 0]), (1011, [0, 0, 200])):
        size = 8 if tile != 1002 else 16  # tiles of different sizes are resized to one
        _write_texture(stage_dir, f"udim.{tile}.png", np.full((size, size, 3), colour, np.uint8))
    stage = _stage(stage_dir, 'token inputs:sourceColorSpace = "raw"', st_range=(0, 2),
                   file="@./udim.<UDIM>.png@")
    got = _quadrants(_albedo(render_to, stage)[0])
    v = 200 / 255
    np.testing.assert_allclose(got["bl"], [v, 0, 0], atol=0.01)  # 1001: u 0-1, v 0-1
    np.testing.assert_allclose(got["br"], [0, v, 0], atol=0.01)  # 1002
    np.testing.assert_allclose(got["tl"], [0, 0, v], atol=0.01)  # 1011
    np.testing.assert_allclose(got["tr"], [0, 0, 0], atol=0.01)  # 1012 is missing: black


def test_emissive_and_occlusion_textures_deferred_and_forward(render_to, stage_dir):
    """Textured emission and occlusion need the extended G-buffer: the lighting result is then
    the emission texture plus the ambient term times the occlusion texture, in both paths."""
    _write_texture(stage_dir)
    extra = '''color3f inputs:emissiveColor.connect = </Looks/M/Tex.outputs:rgb>
            float inputs:occlusion.connect = </Looks/M/Tex.outputs:r>'''
    stage = _stage(stage_dir, 'token inputs:sourceColorSpace = "raw"\n'
                              '            float4 inputs:scale = (1.5, 1.5, 1.5, 1)', normal_map=extra)
    text = stage.read_text() + '''
def DistantLight "Off" {
    float inputs:intensity = 0
}
'''
    stage.write_text(text)
    overrides = ["lighting.ambient=[1, 1, 1]"]
    out, manifest = render_to(stage, pipeline="deferred_basic", resolution=f"{SIZE}x{SIZE}",
                              overrides=overrides)
    assert manifest["stats"]["gbuffer_bytes_per_pixel"] == 40
    got = _quadrants(channels_by_name(out / "lighting.exr", ("R", "G", "B")))
    v = 1.5 * 128 / 255  # scaled texel
    # top-left texel (v, 0, 0): emission (v, 0, 0) + ambient * albedo (v, 0, 0) * occlusion v
    np.testing.assert_allclose(got["tl"], [v + v * v, 0, 0], rtol=2e-3)
    np.testing.assert_allclose(got["tr"], [0, v, 0], rtol=5e-3, atol=1e-3)  # occlusion r = 0
    fwd, _ = render_to(stage, pipeline="forward", resolution=f"{SIZE}x{SIZE}",
                       overrides=[o.replace("lighting.", "forward.") for o in overrides])
    a = channels_by_name(out / "lighting.exr", ("R", "G", "B"))
    b = channels_by_name(fwd / "lighting.exr", ("R", "G", "B"))
    assert np.abs(a - b).max() < 1e-3 * a.max()


def test_diffuse_color_from_a_primvar_reader(render_to, stage_dir):
    body = '''
def Camera "Cam" {
    double3 xformOp:translate = (0, 0, 8)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Material "FromPrimvar" {
    string inputs:colorName = "tint"
    token outputs:surface.connect = </FromPrimvar/Surface.outputs:surface>
    def Shader "Surface" {
        uniform token info:id = "UsdPreviewSurface"
        color3f inputs:diffuseColor.connect = </FromPrimvar/Reader.outputs:result>
        float inputs:roughness.connect = </FromPrimvar/Rough.outputs:result>
        token outputs:surface
    }
    def Shader "Reader" {
        uniform token info:id = "UsdPrimvarReader_float3"
        string inputs:varname.connect = </FromPrimvar.inputs:colorName>
        float3 inputs:fallback = (1, 0, 1)
        float3 outputs:result
    }
    def Shader "Rough" {
        uniform token info:id = "UsdPrimvarReader_float"
        string inputs:varname = "rough"
        float outputs:result
    }
}
def Mesh "Tinted" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-2, -2, 0), (0, -2, 0), (0, 2, 0), (-2, 2, 0)]
    color3f[] primvars:tint = [(0.1, 0.7, 0.2)] (interpolation = "constant")
    uniform token subdivisionScheme = "none"
    rel material:binding = </FromPrimvar>
}
def Mesh "Untinted" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(0, -2, 0), (2, -2, 0), (2, 2, 0), (0, 2, 0)]
    uniform token subdivisionScheme = "none"
    rel material:binding = </FromPrimvar>
}
'''
    out, manifest = render_to(write_stage(stage_dir, body), resolution="64x32")
    albedo = channels_by_name(out / "albedo.exr", ("R", "G", "B"))
    np.testing.assert_allclose(albedo[16, 20], [0.1, 0.7, 0.2], atol=1e-3)  # the primvar
    np.testing.assert_allclose(albedo[16, 44], [1, 0, 1], atol=1e-3)  # the reader's fallback
    # roughness reads the primvar 'rough', which neither mesh has: the reader's fallback, 0
    # (not UsdPreviewSurface's 0.5), as Storm shows it
    rough = channels_by_name(out / "material.exr", ("roughness",))
    np.testing.assert_allclose(rough[16, [20, 44], 0], [0.0, 0.0], atol=1e-3)
    assert not any("roughness" in w for w in manifest["warnings"])


def test_specular_clearcoat_ior_textures_deferred_equals_forward(render_to, stage_dir):
    _write_texture(stage_dir)
    extra = '''int inputs:useSpecularWorkflow = 1
            color3f inputs:specularColor.connect = </Looks/M/Tex.outputs:rgb>
            float inputs:clearcoat.connect = </Looks/M/Tex.outputs:r>
            float inputs:clearcoatRoughness.connect = </Looks/M/Tex.outputs:g>
            float inputs:ior.connect = </Looks/M/Tex.outputs:b>
            float inputs:roughness = 0.3'''
    stage = _stage(stage_dir, 'token inputs:sourceColorSpace = "raw"\n'
                              '            float4 inputs:scale = (1, 1, 3, 1)\n'
                              '            float4 inputs:bias = (0, 0, 1, 0)', normal_map=extra)
    # every pixel's own loop, as forward's fragments
    out, manifest = render_to(stage, pipeline="deferred_basic", resolution=f"{SIZE}x{SIZE}",
                              headlight=True, overrides=["lighting.shading_rate=full"])
    assert manifest["stats"]["gbuffer_bytes_per_pixel"] == 40
    fwd, _ = render_to(stage, pipeline="forward", resolution=f"{SIZE}x{SIZE}", headlight=True)
    a = channels_by_name(out / "lighting.exr", ("R", "G", "B"))
    b = channels_by_name(fwd / "lighting.exr", ("R", "G", "B"))
    assert a.max() > 0.05 and np.abs(a - b).max() < 1e-3 * a.max()
    # the texture matters: quadrants with different specular texels differ in the specular lobe
    plain = _stage(stage_dir, 'token inputs:sourceColorSpace = "raw"',
                   normal_map='int inputs:useSpecularWorkflow = 1\n            float inputs:roughness = 0.3')
    ref, _ = render_to(plain, pipeline="deferred_basic", resolution=f"{SIZE}x{SIZE}", headlight=True)
    c = channels_by_name(ref / "lighting.exr", ("R", "G", "B"))
    assert np.abs(a - c).max() > 0.01


def test_minified_texture_is_filtered_through_mipmaps(render_to, stage_dir):
    """A one-texel black-and-white checkerboard of 512 x 512 texels, 8 texels a pixel: sampled
    from mipmaps it reads as its average grey everywhere, where one level would alias to
    black and white."""
    y, x = np.mgrid[0:512, 0:512]
    checker = np.repeat((((x + y) % 2) * 255).astype(np.uint8)[..., None], 3, axis=2)
    _write_texture(stage_dir, texels=checker)
    img, _ = _albedo(render_to, _stage(stage_dir, 'token inputs:sourceColorSpace = "raw"'))
    inner = img[8:-8, 8:-8]
    assert abs(inner.mean() - 0.5) < 0.02
    assert inner.std() < 0.03


@pytest.mark.parametrize("name, fmt, scale", [("tex16.tif", "uint16", 65535), ("texf.exr", "float", 1.0),
                                              ("tex.jpg", "uint8", 255), ("tex.tif", "uint8", 255)])
def test_texture_formats_and_bit_depths(render_to, stage_dir, name, fmt, scale):
    """16-bit TIFF, float EXR, JPEG and 8-bit TIFF read through OpenImageIO to the same texels
    (raw colour space: the stored values themselves)."""
    v = 128 / 255
    texels = (TEXELS / 128 * v * scale).astype(np.float32 if fmt == "float" else fmt)
    _write_texture(stage_dir, name, texels, fmt)
    got = _quadrants(_albedo(render_to, _stage(stage_dir, 'token inputs:sourceColorSpace = "raw"',
                                               file=f"@./{name}@"))[0])
    tol = 0.03 if name.endswith(".jpg") else 0.005
    np.testing.assert_allclose(got["tl"], [v, 0, 0], atol=tol)
    np.testing.assert_allclose(got["br"], [v, v, v], atol=tol)


def test_grey_texture_feeds_all_three_channels(render_to, stage_dir):
    grey = TEXELS[..., :1].copy()  # red channel only: 128 top-left and bottom-right
    _write_texture(stage_dir, texels=grey)
    got = _quadrants(_albedo(render_to, _stage(stage_dir, 'token inputs:sourceColorSpace = "raw"'))[0])
    v = 128 / 255
    np.testing.assert_allclose(got["tl"], [v, v, v], atol=0.005)
    np.testing.assert_allclose(got["tr"], [0, 0, 0], atol=0.005)
