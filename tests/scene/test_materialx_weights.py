"""MaterialX weights that scale a lobe: a specular weight of 0 leaves a Lambert surface (no
highlight, no Fresnel rim: not UsdPreviewSurface's specular workflow with specularColor 0,
whose F90 stays 1), and the weight scales the specular lobe linearly, whether constant or
read per pixel from an image."""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest
from helpers.reference import interior
from helpers.stages import write_stage
from test_materialx import SCENE  # a sphere under a normalized DistantLight of intensity 3

from usdrender.output.images import channels_by_name
from usdrender.scene import extract_scene, open_stage, resolve_time

pytestmark = pytest.mark.gl

RES = 32
# the surfaces' names for the same inputs
NAMES = {"ND_standard_surface_surfaceshader": {"base": "base", "specular": "specular"},
         "ND_open_pbr_surface_surfaceshader": {"base": "base_weight", "specular": "specular_weight"}}
ALBEDO = 0.5


def _looks(node_id: str, specular: str, roughness: float = 0.0, nodes: str = "") -> str:
    names = NAMES[node_id]
    return SCENE + f'''
def Scope "Looks" {{
    def Material "M" {{
        token outputs:mtlx:surface.connect = </Looks/M/Surface.outputs:out>
        def Shader "Surface" {{
            uniform token info:id = "{node_id}"
            float inputs:{names["base"]} = 1
            color3f inputs:base_color = ({ALBEDO}, {ALBEDO}, {ALBEDO})
            float inputs:specular_roughness = {roughness}
            float inputs:{names["specular"]}{specular}
            token outputs:out
        }}{nodes}
    }}
}}
'''


def _render(render_to, folder, body, pipeline="deferred_basic"):
    folder.mkdir(exist_ok=True)
    stage = write_stage(folder, body)
    out, manifest = render_to(stage, resolution=f"{RES}x{RES}", pipeline=pipeline,
                              overrides=["aovs=[lighting]"] if pipeline == "forward" else [])
    lit = channels_by_name(out / "lighting.exr", ("R", "G", "B", "A"))
    return lit, out, stage, manifest


@pytest.mark.parametrize("node_id", list(NAMES), ids=lambda n: n[3:-len("_surfaceshader")])
def test_specular_weight_zero_is_lambert_even_at_roughness_zero(render_to, stage_dir, node_id):
    """The StandardShaderBall's neutral material: specular 0, specular_roughness 0. Storm draws
    it matte; a lobe with F90 1 drew a mirror-like rim."""
    lit, out, stage_path, _ = _render(render_to, stage_dir / "zero", _looks(node_id, " = 0"))
    stage = open_stage(str(stage_path))
    scene = extract_scene(stage, resolve_time(stage, None))
    material = next(m for m in scene.materials if m.path == "/Looks/M")
    assert material.specular_tinted and material.specular_color == (0.0, 0.0, 0.0)
    assert material.roughness == 0.0 and material.diffuse_color == (ALBEDO,) * 3
    normal = channels_by_name(out / "normal.exr", ("N.x", "N.y", "N.z"))
    to_light = -np.asarray(scene.lights.direction[0], np.float64)
    lambert = ALBEDO / np.pi * 3.0 * np.clip(normal @ to_light, 0.0, None)
    inside = interior(lit[..., 3] > 0.999, margin=1)
    assert inside.sum() > 200 and lambert[inside].max() > 0.3
    np.testing.assert_allclose(lit[..., :3][inside], np.repeat(lambert[inside, None], 3, axis=-1),
                               atol=3e-3)


@pytest.mark.parametrize("node_id", list(NAMES), ids=lambda n: n[3:-len("_surfaceshader")])
def test_specular_weight_scales_the_highlight_linearly(render_to, stage_dir, node_id):
    lit = {w: _render(render_to, stage_dir / f"w{w}", _looks(node_id, f" = {w}", 0.3))[0][..., :3]
           for w in (0.0, 0.5, 1.0)}
    highlight = lit[1.0] - lit[0.0]
    assert highlight.max() > 0.3  # weight 1 has a highlight that weight 0 lacks
    np.testing.assert_allclose(lit[0.5], (lit[0.0] + lit[1.0]) / 2, atol=2e-3 * lit[1.0].max())


def test_a_specular_weight_read_per_pixel_is_the_constant_one(render_to, stage_dir):
    """specular from an image (uniform 128/255): the graph drives the tint per pixel, through
    the extended G-buffer in the deferred path and directly in the forward one."""
    folder = stage_dir / "image"
    folder.mkdir()
    out = oiio.ImageOutput.create(str(folder / "grey.png"))
    out.open(str(folder / "grey.png"), oiio.ImageSpec(8, 8, 1, "uint8"))
    out.write_image(np.full((8, 8, 1), 128, np.uint8))
    out.close()
    node_id = "ND_standard_surface_surfaceshader"
    image = '''
        def Shader "Weight" {
            uniform token info:id = "ND_image_float"
            asset inputs:file = @./grey.png@
            float outputs:out
        }'''
    body = _looks(node_id, ".connect = </Looks/M/Weight.outputs:out>", 0.3, image)
    deferred, _, stage_path, manifest = _render(render_to, folder, body)
    assert not [w for w in manifest["warnings"] if "/Looks/M" in w], manifest["warnings"]
    stage = open_stage(str(stage_path))
    material = next(m for m in extract_scene(stage, resolve_time(stage, None)).materials
                    if m.path == "/Looks/M")
    assert material.graph is not None and "specularColor" in material.graph.fields
    forward = _render(render_to, folder, body, pipeline="forward")[0]
    constant = _render(render_to, stage_dir / "constant", _looks(node_id, f" = {128 / 255}", 0.3))[0]
    assert (constant[..., :3] - _render(render_to, stage_dir / "none", _looks(node_id, " = 0", 0.3))[0][
        ..., :3]).max() > 0.15
    np.testing.assert_allclose(deferred, constant, atol=2e-3 * constant.max())
    np.testing.assert_allclose(forward, constant, atol=2e-3 * constant.max())
