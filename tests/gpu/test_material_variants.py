"""Material program variants: materials that differ only in constants share one program, a
textured input makes another, each frame compiles only the variants it draws, and the programs
that a session has compiled are not compiled again (warmup, then a render, in one session)."""

import numpy as np
import OpenImageIO as oiio
import pytest
from helpers.stages import write_stage

from usdrender.gpu.material_variants import CONSTANT
from usdrender.passes.common.material_programs import DYNAMIC

pytestmark = pytest.mark.gl

TEXELS = np.full((8, 8, 3), (200, 40, 40), np.uint8)


def _material(name: str, diffuse: str, scope: str = "Looks") -> str:
    return f'''
    def Material "{name}" {{
        token outputs:surface.connect = </{scope}/{name}/Surface.outputs:surface>
        def Shader "Surface" {{
            uniform token info:id = "UsdPreviewSurface"
            {diffuse}
            token outputs:surface
        }}
        def Shader "Reader" {{
            uniform token info:id = "UsdPrimvarReader_float2"
            string inputs:varname = "st"
            float2 outputs:result
        }}
        def Shader "Tex" {{
            uniform token info:id = "UsdUVTexture"
            asset inputs:file = @./tex.png@
            float2 inputs:st.connect = </{scope}/{name}/Reader.outputs:result>
            float4 inputs:scale = (0.5, 0.5, 0.5, 1)
            float3 outputs:rgb
        }}
    }}'''


def textured_material(scope: str, name: str, extra: str = "") -> str:
    """Material ``name`` under ``scope`` whose diffuseColor reads ./tex.png at half scale."""
    return _material(name, f"color3f inputs:diffuseColor.connect = </{scope}/{name}/Tex.outputs:rgb>"
                     + extra, scope)


def write_texture(path, texels) -> None:
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(texels.shape[1], texels.shape[0], texels.shape[2], "uint8"))
    out.write_image(np.ascontiguousarray(texels))
    out.close()


def _quad(name: str, x: float, material: str) -> str:
    return f'''
def Mesh "{name}" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [({x}, -1, 0), ({x + 1}, -1, 0), ({x + 1}, 1, 0), ({x}, 1, 0)]
    texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (interpolation = "vertex")
    uniform token subdivisionScheme = "none"
    rel material:binding = </Looks/{material}>
}}'''


def textured_stage(folder):
    """Four quads left to right: two constant materials (red, blue), two textured ones (the
    second metallic, a constant the first lacks)."""
    write_texture(folder / "tex.png", TEXELS)
    looks = "".join([_material("Red", "color3f inputs:diffuseColor = (1, 0, 0)"),
                     _material("Blue", "color3f inputs:diffuseColor = (0, 0, 1)\n"
                                       "            float inputs:roughness = 0.2"),
                     textured_material("Looks", "TexA"),
                     textured_material("Looks", "TexB", "\n            float inputs:metallic = 1")])
    quads = "".join(_quad(n, x, m) for n, x, m in (("A", -2, "Red"), ("B", -1, "Blue"),
                                                   ("C", 0, "TexA"), ("D", 1, "TexB")))
    return write_stage(folder, f'''
def Camera "Cam" {{
    token projection = "orthographic"
    float horizontalAperture = 40
    float verticalAperture = 20
    double3 xformOp:translate = (0, 0, 5)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
def Scope "Looks" {{{looks}
}}{quads}
''')


def _gbuffer_only():
    from usdrender.passes import REGISTRY, load_builtin
    from usdrender.pipeline.model import Pipeline

    load_builtin()
    return Pipeline.build([REGISTRY["gbuffer"].example()], ["albedo"], resolution=(32, 16))


def test_materials_differing_in_constants_share_a_program_and_a_texture_makes_another(stage_dir):
    from usdrender.session import RenderSession
    from usdrender.timed_frames import TimedFrames

    stage = textured_stage(stage_dir)
    with RenderSession() as session:
        frames = TimedFrames(session)
        frames.load(str(stage))
        gpu = session.gpu_scene
        names = [m.path.rsplit("/", 1)[-1] for m in gpu.scene.materials]
        variant = dict(zip(names, gpu.variants, strict=True))
        assert variant["Red"] == variant["Blue"] == CONSTANT
        assert variant["TexA"] == variant["TexB"] != CONSTANT
        assert variant["TexA"].label == "diffuseColor"
        before = session.programs.compiled
        graph = frames.graph(_gbuffer_only())
        frames.warm(graph)
        # one program per variant drawn: two, not one per material (four)
        assert session.programs.compiled - before == 2
        albedo = graph.read_aov("albedo").pixels
        # the one dynamic program (every texture branch chosen per draw, the code before
        # variants) draws the same G-buffer
        gbuffer = next(n.instance for n in graph.nodes if n.name == "gbuffer")
        gbuffer.programs.override = DYNAMIC
        graph.execute()
        np.testing.assert_array_equal(graph.read_aov("albedo").pixels, albedo)
        frames.release(graph)
    row = albedo[8]
    # the constants still differ per material, the texture (times each one's scale) per texel
    np.testing.assert_allclose(row[4, :3], [1, 0, 0], atol=1e-3)
    np.testing.assert_allclose(row[12, :3], [0, 0, 1], atol=1e-3)
    texel = (200 / 255) ** 2.2 * 0.5
    np.testing.assert_allclose(row[20, 0], texel, rtol=0.03)
    np.testing.assert_allclose(row[28, 0], texel, rtol=0.03)


def test_a_warm_session_compiles_nothing_for_the_same_stage(stage_dir):
    """What warmup compiled (its frames of the pipeline) a render on the same session finds:
    the second graph of the same stage and pipeline links no program."""
    from usdrender.session import RenderSession
    from usdrender.timed_frames import TimedFrames

    stage = textured_stage(stage_dir)
    with RenderSession() as session:
        frames = TimedFrames(session)
        frames.load(str(stage))
        compiled = []
        for _ in range(2):
            graph = frames.graph(_gbuffer_only())
            frames.warm(graph)
            frames.release(graph)
            compiled.append(session.programs.compiled)
        assert compiled[0] > 0 and compiled[1] == compiled[0]
