"""Small stages written on the fly: a preview material, a square camera, a lit floor."""

from __future__ import annotations

import functools
import textwrap
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DEFAULT_SCENE = REPO / "scenes" / "default.usda"


def write_stage(folder: Path, body: str, name: str = "stage.usda", up_axis: str = "Y") -> Path:
    path = folder / name
    path.write_text(f'#usda 1.0\n(\n    upAxis = "{up_axis}"\n    metersPerUnit = 1\n)\n'
                    + textwrap.dedent(body))
    return path


COLOUR_INPUTS = ("diffuseColor", "emissiveColor", "specularColor")


def _input_type(name: str) -> str:
    if name in COLOUR_INPUTS:
        return "color3f"
    return "int" if name == "useSpecularWorkflow" else "float"


def preview_material(name: str, readers: dict | None = None, **inputs) -> str:
    """A UsdPreviewSurface Material prim (under /Looks) as usda text. ``readers``: input ->
    (varname, fallback or None) for a UsdPrimvarReader_float3 on colour inputs and a
    UsdPrimvarReader_float on the others."""
    lines, nodes = [], []
    for key, value in inputs.items():
        lines.append(f"            {_input_type(key)} inputs:{key} = {value}")
    for i, (key, (varname, fallback)) in enumerate((readers or {}).items()):
        kind = "float3" if key in COLOUR_INPUTS else "float"
        lines.append(f"            {_input_type(key)} inputs:{key}.connect = "
                     f"</Looks/{name}/Reader{i}.outputs:result>")
        fb = f"\n            {kind} inputs:fallback = {fallback}" if fallback is not None else ""
        nodes.append(f'''
        def Shader "Reader{i}"
        {{
            uniform token info:id = "UsdPrimvarReader_{kind}"
            string inputs:varname = "{varname}"{fb}
            {kind} outputs:result
        }}''')
    body = "\n".join(lines)
    return f'''
    def Material "{name}"
    {{
        token outputs:surface.connect = </Looks/{name}/Surface.outputs:surface>
        def Shader "Surface"
        {{
            uniform token info:id = "UsdPreviewSurface"
{body}
            token outputs:surface
        }}{"".join(nodes)}
    }}
'''


def ortho_camera(aperture: float, translate: str = "(0, 0, 5)", rotate_xyz: str | None = None) -> str:
    """An orthographic camera, by default 5 units up +Z looking down -Z, ``aperture`` square in
    USD's orthographic aperture units, tenths of a scene unit (3.0 sees 0.3 units across);
    ``rotate_xyz``: a rotateXYZ op after the translation."""
    ops = '["xformOp:translate"]' if rotate_xyz is None else \
        f'["xformOp:translate", "xformOp:rotateXYZ"]\n    float3 xformOp:rotateXYZ = {rotate_xyz}'
    return f'''
def Camera "Cam" {{
    token projection = "orthographic"
    float horizontalAperture = {aperture:g}
    float verticalAperture = {aperture:g}
    double3 xformOp:translate = {translate}
    uniform token[] xformOpOrder = {ops}
}}
'''


def square_camera(translate: str, rotate_x: float | None = None, focal: float = 50) -> str:
    """A camera (50 mm by default) with a 24 x 24 aperture, as usda text (tests/reference.py's
    rays)."""
    ops = '["xformOp:translate"]' if rotate_x is None else \
        f'["xformOp:translate", "xformOp:rotateX"]\n    float xformOp:rotateX = {rotate_x}'
    return f'''
def Camera "Cam" {{
    float focalLength = {focal}
    float horizontalAperture = 24
    float verticalAperture = 24
    float2 clippingRange = (1, 100)
    double3 xformOp:translate = {translate}
    uniform token[] xformOpOrder = {ops}
}}
'''


# A grey floor seen straight from above from y = 6: the closed-form sphere-light tests put
# lights over it.
FLOOR_VIEW = square_camera("(0, 6, 0)", -90) + '''
def Mesh "Floor" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-4, 0, 4), (4, 0, 4), (4, 0, -4), (-4, 0, -4)]
    rel material:binding = </Looks/Floor>
}
'''


def floor_stage(folder: Path, lights: str) -> Path:
    looks = 'def Scope "Looks" {' + preview_material("Floor", diffuseColor="(0.5, 0.5, 0.5)") + "}\n"
    return write_stage(folder, FLOOR_VIEW + looks + lights)


def light_prim(kind: str, name: str, attrs: str, translate=(0.0, 0.0, 0.0), rotate=(0.0, 0.0, 0.0),
               schemas: str = "") -> str:
    """A UsdLux light prim as usda text: ``attrs`` (its inputs, one per line), placed by a
    translate and an XYZ rotation (degrees); ``schemas``: an applied API such as ShapingAPI."""
    api = f' (prepend apiSchemas = ["{schemas}"])' if schemas else ""
    return f'''
def {kind} "{name}"{api} {{
{attrs}
    double3 xformOp:translate = ({", ".join(f"{float(c):.9g}" for c in translate)})
    float3 xformOp:rotateXYZ = ({", ".join(f"{float(c):.9g}" for c in rotate)})
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
}}
'''


def nan_emissive_stage(folder: Path) -> Path:
    """A quad filling an orthographic view, its emissive red from a float texture of NaNs
    (which the CPU cannot see: material values are checked there), under one distant light."""
    import numpy as np

    from usdrender.output.images import write_exr

    texels = np.zeros((4, 4, 3), np.float32)
    texels[..., 0] = np.nan
    write_exr(folder / "nan.exr", texels, ("R", "G", "B"), precision="float")
    return write_stage(folder, NAN_EMISSIVE)


NAN_EMISSIVE = ortho_camera(10) + '''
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


def small_lit_stage(folder: Path, glass: bool = True) -> Path:
    """A few hundred triangles that every pass of the default pipeline works on: a floor, a box
    and a glass pane (Y up), a shadowing sphere light, an emissive patch above bloom's
    threshold and the default scene's textured sky dome. For tests of the pipeline's mechanics,
    which the default scene's 36,000 triangles drawn into its ~120 shadow, occlusion and
    bounce views only make slower. ``glass``: False leaves the pane out (a pipeline without a
    transparent pass warns that it draws it opaque)."""
    looks = 'def Scope "Looks" {' + preview_material("Grey", diffuseColor="(0.5, 0.5, 0.5)", roughness=0.4) \
        + preview_material("Glass", diffuseColor="(0.2, 0.5, 0.9)", opacity=0.4, roughness=0.2) \
        + preview_material("Lamp", diffuseColor="(0, 0, 0)", emissiveColor="(8, 6, 4)") + "}\n"
    quad = '''
def Mesh "{name}" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = {points}
    rel material:binding = </Looks/{material}>
}}
'''
    body = square_camera("(0, 1.5, 7)", -10) + looks + quad.format(
        name="Floor", material="Grey", points="[(-4, 0, 4), (4, 0, 4), (4, 0, -4), (-4, 0, -4)]") \
        + (quad.format(name="Pane", material="Glass",
                       points="[(-2.5, 0, 1.5), (-0.5, 0, 1.5), (-0.5, 1.5, 1.5), (-2.5, 1.5, 1.5)]")
           if glass else "") \
        + quad.format(name="Patch", material="Lamp",
                      points="[(1.2, 1, 0.5), (1.8, 1, 0.5), (1.8, 1.6, 0.5), (1.2, 1.6, 0.5)]") + f'''
def Cube "Box" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
    double size = 1
    double3 xformOp:translate = (0.3, 0.5, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
    rel material:binding = </Looks/Grey>
}}
def SphereLight "Bulb" (prepend apiSchemas = ["ShadowAPI"]) {{
    float inputs:intensity = 300
    float inputs:radius = 0.1
    bool inputs:shadow:enable = true
    double3 xformOp:translate = (-1, 3, 1)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
def DomeLight "Sky" {{
    float inputs:intensity = 1
    asset inputs:texture:file = @{REPO / "scenes" / "sky.exr"}@
    token inputs:texture:format = "latlong"
}}
'''
    return write_stage(folder, body, "small_lit.usda")


@functools.cache
def default_scene_extracted():
    """The default scene as extract_scene gives it, once per test process: shared, so read it,
    never change it."""
    from usdrender.scene import extract_scene, open_stage, resolve_time

    stage = open_stage(str(DEFAULT_SCENE))
    return extract_scene(stage, resolve_time(stage, None), stage_path=str(DEFAULT_SCENE))
