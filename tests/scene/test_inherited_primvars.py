"""Constant primvars inherited down the namespace and through instances (UsdGeomPrimvarsAPI):
displayColor and displayOpacity on ancestors and instance roots, reader primvars alike, the
closer primvar winning, checked on the extracted scene and in the G-buffer's albedo."""

import numpy as np
import pytest
from helpers.stages import preview_material, write_stage
from test_points_curves import ORTHO

from usdrender.output.images import channels_by_name
from usdrender.scene import extract_scene, open_stage, resolve_time

pytestmark = pytest.mark.gl


def _quad(name: str, x: float, y: float = 0.0, extra: str = "") -> str:
    corners = ", ".join(f"({x + dx}, {y + dy}, 0)" for dx, dy in
                        ((-0.4, -0.4), (0.4, -0.4), (0.4, 0.4), (-0.4, 0.4)))
    return f'''
    def Mesh "{name}" {{
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [{corners}]
        uniform token subdivisionScheme = "none"
        {extra}
    }}'''


# A prototype of two quads (the upper one has its own yellow), instanced three times: A's root
# is red, B's blue, C's root has none but its parent Group is green.
INSTANCES = '''
class Xform "Proto" {
    def Xform "Inner" {''' + _quad("Plain", 0, -0.5) + _quad(
    "Own", 0, 0.5, "color3f[] primvars:displayColor = [(1, 1, 0)]") + '''
    }
}
def Xform "A" (instanceable = true prepend references = </Proto>) {
    color3f[] primvars:displayColor = [(1, 0, 0)]
    double3 xformOp:translate = (-1.2, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Xform "B" (instanceable = true prepend references = </Proto>) {
    color3f[] primvars:displayColor = [(0, 0, 1)]
}
def Xform "Group" {
    color3f[] primvars:displayColor = [(0, 1, 0)]
    def Xform "C" (instanceable = true prepend references = </Proto>) {
        double3 xformOp:translate = (1.2, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
}
'''


def _fix(body: str) -> str:
    # usda wants each metadatum on its own line
    return body.replace("(instanceable = true prepend references = </Proto>)",
                        "(\n    instanceable = true\n    prepend references = </Proto>\n)")


def _scene(stage_dir, body):
    stage = open_stage(str(write_stage(stage_dir, _fix(body))))
    return extract_scene(stage, resolve_time(stage, None))


def test_display_color_on_instance_roots_colours_their_prototype_prims(stage_dir):
    scene = _scene(stage_dir, INSTANCES)
    by_path = {}
    for mesh in scene.meshes:
        by_path.setdefault(mesh.path.split("/")[-1], []).append(mesh)
    plain = [m for m in by_path["Plain"] if m.instances.shape[0] == 3]
    assert len(plain) == 1  # one mesh for all three instances: colours ride per instance
    mesh = plain[0]
    x = mesh.instances[:, 3, 0]
    colours = {round(float(xi), 1): tuple(c[:3]) for xi, c in zip(x, mesh.instance_primvars, strict=True)}
    assert colours == {-1.2: (1, 0, 0), 0.0: (0, 0, 1), 1.2: (0, 1, 0)}
    own = [m for m in by_path["Own"] if m.instances.shape[0] == 3][0]
    assert own.instance_primvars is None  # its own displayColor wins over every root's
    np.testing.assert_allclose(own.colors[:, :3], 1.0 * np.array([[1, 1, 0]] * 4))


def test_instance_root_colours_render(render_to, stage_dir):
    out, _ = render_to(write_stage(stage_dir, ORTHO + _fix(INSTANCES)), resolution="80x80",
                       pipeline="deferred_basic")
    albedo = channels_by_name(out / "albedo.exr", ("R", "G", "B"))
    # 20 pixels per unit, centre at (40, 40); lower quads at y = -0.5, upper at +0.5
    for x, colour in ((-1.2, (1, 0, 0)), (0.0, (0, 0, 1)), (1.2, (0, 1, 0))):
        col = int(40 + x * 20)
        np.testing.assert_allclose(albedo[50, col], colour, atol=1e-3)
        np.testing.assert_allclose(albedo[30, col], (1, 1, 0), atol=1e-3)


def test_closer_constant_primvar_overrides_an_inherited_one(stage_dir):
    body = '''
def Xform "Outer" {
    color3f[] primvars:displayColor = [(1, 0, 0)]
    float primvars:displayOpacity = 0.5
    def Xform "Mid" {
        color3f[] primvars:displayColor = [(0, 1, 0)]
''' + _quad("Near", 0) + _quad("Mine", 1, extra="color3f[] primvars:displayColor = [(0, 0, 1)]") + '''
    }
''' + _quad("Far", 2) + '''
    def Xform "Uniform" {
        color3f[] primvars:displayColor = [(1, 1, 1)] (interpolation = "uniform")
''' + _quad("NotConstant", 3) + '''
    }
}
'''
    scene = _scene(stage_dir, body)
    colour = {m.path.split("/")[-1]: tuple(m.colors[0, :3]) for m in scene.meshes}
    assert colour == {"Near": (0, 1, 0), "Mine": (0, 0, 1), "Far": (1, 0, 0),
                      # only constant primvars inherit: a uniform one on the parent is not
                      # inherited and, as UsdGeomPrimvarsAPI has it, hides Outer's red too
                      "NotConstant": (0.5, 0.5, 0.5)}
    # displayOpacity inherited from Outer makes every unbound prim translucent, as in Storm
    for mesh in scene.meshes:
        material = scene.materials[mesh.groups[0].material]
        assert material.path == "<displayColor, displayOpacity>"
        assert mesh.colors[0, 3] == pytest.approx(0.5)


def test_reader_primvars_inherit_like_display_color(stage_dir):
    looks = 'def Scope "Looks" {' + preview_material(
        "Tinted", readers={"diffuseColor": ("tint", "(0.5, 0.5, 0.5)")}) + "}\n"
    body = looks + '''
def Xform "Set" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    color3f primvars:tint = (0.2, 0.4, 0.6)
    rel material:binding = </Looks/Tinted>
''' + _quad("Leaf", 0) + '''
}
'''
    scene = _scene(stage_dir, body)
    (mesh,) = scene.meshes
    assert scene.materials[mesh.groups[0].material].path == "/Looks/Tinted"
    np.testing.assert_allclose(mesh.colors[:, :3], [[0.2, 0.4, 0.6]] * 4, atol=1e-6)
