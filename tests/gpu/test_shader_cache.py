"""The driver's shader cache across processes: `usdrender warmup` fills a folder that a later
render through the same pipeline finds complete, and a folder that cannot be written is a clear
error."""

import subprocess
import sys

import pytest
from helpers.stages import DEFAULT_SCENE, square_camera, write_stage
from test_material_variants import TEXELS, textured_material, write_texture

pytestmark = pytest.mark.gl


def _cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "usdrender", *args], capture_output=True,
                          text=True, timeout=300, env=env)


def _files(folder):
    return sorted(p.relative_to(folder) for p in folder.rglob("*") if p.is_file())


def _small_stage(folder):
    """A cube under a distant light: few programs to compile (no dome, one light kind), which
    is all the warm-up test needs of a stage."""
    return write_stage(folder, square_camera("(0, 0, 6)") + '''
def DistantLight "Sun" {
    float inputs:intensity = 2
}
def Cube "Box" {
}
''', "small.usda")


def _with_a_textured_quad(folder, base):
    """``base`` with one more quad, textured: the same programs but one G-buffer variant more."""
    write_texture(folder / "tex.png", TEXELS)
    stage = folder / "textured.usda"
    stage.write_text(f'''#usda 1.0
(
    subLayers = [@{base}@]
)
def Scope "TexturedLooks" {{{textured_material("TexturedLooks", "Tex")}
}}
def Mesh "TexturedQuad" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-0.5, 0, 0), (0.5, 0, 0), (0.5, 1, 0), (-0.5, 1, 0)]
    texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (interpolation = "vertex")
    rel material:binding = </TexturedLooks/Tex>
}}
''')
    return stage


def test_warmup_compiles_everything_a_render_then_needs(tmp_path):
    cache, stage = tmp_path / "cache", _small_stage(tmp_path)
    # bloom: its upsample is one of the programs for which llvmpipe compiles a variant more
    # when the program comes from the cache than when it was just linked
    pipeline = tmp_path / "basic_bloom.yaml"
    pipeline.write_text("version: 1\npasses:\n  - gbuffer: {}\n"
                        "  - lighting: {}\n  - bloom: {}\n  - tonemap: {}\n  - display: {}\n")
    # --any-size: the 96x54 render below differs from 240x135 in the power-of-two class of
    # some targets (the light grid's tiles)
    result = _cli("warmup", str(stage), "-p", str(pipeline), "--shader-cache", str(cache),
                  "--res", "240x135", "--any-size")
    assert result.returncode == 0, result.stderr
    assert "programs for 1 pipeline(s)" in result.stderr and str(cache) in result.stderr
    primed = _files(cache)
    assert len(primed) > 5
    for res in ("240x135", "96x54"):
        render = _cli("render", str(stage), "-p", str(pipeline), "--res", res, "-o",
                      str(tmp_path / res), "--shader-cache", str(cache))
        assert render.returncode == 0, render.stderr
        assert _files(cache) == primed  # nothing left to compile: the first render starts warm
    # and it is the cache used: a stage with a textured material adds its G-buffer variant (one
    # small program; the forward pipeline's programs took longer than the rest of this test)
    other = _cli("render", str(_with_a_textured_quad(tmp_path, stage)), "-p", "deferred_basic",
                 "--res", "48x27", "-o", str(tmp_path / "out2"), "--shader-cache", str(cache))
    assert other.returncode == 0 and len(_files(cache)) > len(primed), other.stderr


def test_an_unwritable_shader_cache_is_exit_2(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for args in (["warmup"], ["render", str(DEFAULT_SCENE), "-o", str(tmp_path / "o")]):
        result = _cli(*args, "--shader-cache", str(blocker / "sub"))
        lines = [line for line in result.stderr.splitlines() if line.strip()]
        assert result.returncode == 2 and len(lines) == 1, result.stderr
        assert "--shader-cache" in lines[0] and "not a writable folder" in lines[0]
        assert not (tmp_path / "o").exists()


SETTINGS = '''
def Scope "Render" {
    def RenderSettings "Main" {
        int2 resolution = (64, 48)
        rel products = </Render/Main/Exr>
        def RenderProduct "Exr" {
            token productName = "shot.exr"
            rel orderedVars = [</Render/Vars/color>, </Render/Vars/depth>, </Render/Vars/N>,
                               </Render/Vars/id>]
        }
    }
    def Scope "Vars" {
        def RenderVar "color" {
            string sourceName = "Ci"
        }
        def RenderVar "depth" {
            string sourceName = "depth"
        }
        def RenderVar "N" {
            string sourceName = "N"
        }
        def RenderVar "id" {
            string sourceName = "curvature"
        }
    }
}
'''


def test_warmup_draws_at_the_size_and_reads_the_aovs_a_render_of_the_stage_would(tmp_path):
    """The stage's RenderSettings decide both: its resolution (unless --res), and the AOVs its
    RenderProducts' vars ask for beside the pipeline's own."""
    from pxr import Usd

    from usdrender.pipeline import load_pipeline
    from usdrender.warmup import _render_settings, _render_size, _rendered_aovs

    stage = Usd.Stage.Open(str(write_stage(tmp_path, SETTINGS)))
    stage.SetMetadata("renderSettingsPrimPath", "/Render/Main")
    settings = _render_settings(stage)
    pipeline = load_pipeline("deferred_basic", [], None)
    assert _render_size(pipeline, settings, None) == (64, 48)
    assert _render_size(pipeline, settings, "32x16") == pipeline.spec.resolution  # --res wins
    aovs = _rendered_aovs(pipeline, settings)
    assert aovs[:len(pipeline.spec.aovs)] == list(pipeline.spec.aovs)
    assert {"beauty", "display", "depth", "normal"} <= set(aovs)  # Ci, depth and N vars
    assert "curvature" not in aovs and len(aovs) == len(set(aovs))
    assert _rendered_aovs(pipeline, None) == list(dict.fromkeys([*pipeline.spec.aovs, "beauty", "display"]))
