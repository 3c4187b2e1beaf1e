"""Materials in a shared session (one stage, one GL context, the scene reused where it can be):
sweep variants that change the working space, or select look variants referencing other .mtlx
documents with other graph shapes, render as each would render alone; a frame range frames a
camera-less stage the same whichever frame a worker renders first."""

import numpy as np
import pytest
from helpers.stages import write_stage
from test_materialx import MTLX, _mtlx_stage
from test_texture_colour import ACES_TEXELS, _file_with_space
from test_textures import SIZE, _stage, _write_texture

from usdrender.output.images import channels_by_name

pytestmark = pytest.mark.gl


def _sweep(stage, out, vary: str, **request):
    from usdrender.render import RenderRequest
    from usdrender.sweep.run import run_sweep
    from usdrender.sweep.spec import parse_vary

    base = RenderRequest(stage=str(stage), outdir=str(out), resolution=f"{SIZE}x{SIZE}",
                         pipeline="deferred_basic", overrides=["aovs=[albedo]"], **request)
    summary = run_sweep(base, [parse_vary(vary)], False, None, ["beauty"], None, True)
    return [(row["labels"][vary.split("=")[0]], out / row["folder"]) for row in summary["variants"]]


def _albedo(folder):
    return channels_by_name(folder / "albedo.exr", ("R", "G", "B"))


def test_sweep_over_the_working_space_decodes_textures_into_each(render_to, stage_dir, tmp_path):
    _write_texture(stage_dir, "tex.exr", ACES_TEXELS, "float")
    stage = _stage(stage_dir, file=_file_with_space("acescg"))
    folders = _sweep(stage, tmp_path / "sweep", "colour.working_space=lin_rec709,ACEScg")
    for space, folder in folders:
        alone, _ = render_to(stage, resolution=f"{SIZE}x{SIZE}", pipeline="deferred_basic",
                             overrides=["aovs=[albedo]", f"colour.working_space={space}"])
        np.testing.assert_allclose(_albedo(folder), _albedo(alone), atol=2e-4, err_msg=space)
    # the two really differ: the second variant did not reuse the first one's decode
    assert np.abs(_albedo(folders[0][1]) - _albedo(folders[1][1])).max() > 0.02


# look "b" tints the texture: a node more, so a graph of another shape than look "a"'s
UNTINTED = '''    <output name="base_color_out" type="color3" nodename="albedo" />'''
TINTED = MTLX.replace(UNTINTED, '''    <multiply name="tint" type="color3">
      <input name="in1" type="color3" nodename="albedo" />
      <input name="in2" type="color3" value="0.3, 1.0, 1.0" />
    </multiply>
    <output name="base_color_out" type="color3" nodename="tint" />''')


def _looks_stage(folder):
    """The textured quad whose /Looks takes its material from a.mtlx or b.mtlx by variant."""
    _write_texture(folder)
    (folder / "b.mtlx").write_text(TINTED)
    stage = _mtlx_stage(folder)  # writes look.mtlx (look "a") and the quad
    text = stage.read_text()
    start, end = text.index('def Scope "Looks"'), text.index('def Mesh "Quad"')
    looks = '''def Scope "Looks" (
    variants = {
        string look = "a"
    }
    prepend variantSets = "look"
) {
    variantSet "look" = {
        "a" (
            prepend references = @./look.mtlx@</MaterialX/Materials>
        ) {
        }
        "b" (
            prepend references = @./b.mtlx@</MaterialX/Materials>
        ) {
        }
    }
}
'''
    stage.write_text(text[:start] + looks + text[end:])
    return stage


def test_sweep_over_look_variants_reads_each_variants_mtlx_and_compiles_its_graph(
        render_to, stage_dir, tmp_path):
    stage = _looks_stage(stage_dir)
    # a again after b: the session must drop b's document, not keep it over a's
    folders = _sweep(stage, tmp_path / "sweep", "variant:/Looks:look=a,b,a")
    images = {}
    for look, folder in folders:
        alone, manifest = render_to(stage, resolution=f"{SIZE}x{SIZE}", pipeline="deferred_basic",
                                    overrides=["aovs=[albedo]"], variants=[f"/Looks:look={look}"])
        assert not [w for w in manifest["warnings"] if "MaterialX" in w]
        images[look] = _albedo(folder)
        np.testing.assert_allclose(images[look], _albedo(alone), atol=1e-3, err_msg=look)
    # b's tint took its red down to 0.3 of a's: the graph of b, not a's and not its constants
    covered = images["a"][..., 0] > 0.1
    ratio = images["b"][..., 0][covered] / images["a"][..., 0][covered]
    np.testing.assert_allclose(ratio, 0.3, atol=0.02)


MOVING = '''
def Sphere "Ball" {
    double radius = 0.5
    double3 xformOp:translate.timeSamples = {1: (-3, 0, 0), 4: (3, 1, -2)}
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
'''


def test_a_frame_range_is_framed_from_the_range_whichever_frame_comes_first(stage_dir, tmp_path):
    """Workers render frames out of order: a FrameRenderer whose first frame is the last of the
    range frames it as one that starts at the first."""
    from usdrender.frame_renderer import FrameRenderer
    from usdrender.render import RenderRequest

    stage = write_stage(stage_dir, MOVING)
    views = {}
    for order in ((1.0, 4.0), (4.0, 1.0)):
        renderer = FrameRenderer(RenderRequest(stage=str(stage), outdir=str(tmp_path / "o"),
                                               frames="1:4", resolution="32x20",
                                               pipeline="deferred_basic"))
        try:
            for t in order:
                views[order, t] = renderer.render(t).record["camera"]["world_to_camera"]
        finally:
            renderer.close()
    assert len({str(v) for v in views.values()}) == 1
