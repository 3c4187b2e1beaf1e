"""Scenegraph instances, PointInstancers, GeomSubsets and implicit prims: extracted without
copies, drawn with instanced draws, and pixel-identical to the same scene written out flat."""

import numpy as np
import pytest
from helpers.stages import preview_material, write_stage

from usdrender.output.images import channels_by_name
from usdrender.scene import extract_scene, open_stage, resolve_time
from usdrender.scene.implicit import capsule, cone, cube, cylinder, plane, sphere

pytestmark = pytest.mark.gl

LOOKS = 'def Scope "Looks" {' + preview_material("Red", diffuseColor="(0.8, 0.1, 0.1)") \
    + preview_material("Blue", diffuseColor="(0.1, 0.2, 0.9)", roughness=0.3) + "}\n"
CAMERA_LIGHT = '''
def Camera "Cam" {
    float focalLength = 30
    double3 xformOp:translate = (0, 1, 14)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def DistantLight "Sun" {
    float inputs:intensity = 3
    bool inputs:normalize = true
    float3 xformOp:rotateXYZ = (-40, 30, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}
'''
CUBE_MESH = '''
def Mesh "Box" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [4, 4, 4, 4, 4, 4]
    int[] faceVertexIndices = [0, 1, 3, 2, 2, 3, 5, 4, 4, 5, 7, 6, 6, 7, 1, 0, 1, 7, 5, 3, 6, 0, 2, 4]
    point3f[] points = [(-0.5, -0.5, 0.5), (0.5, -0.5, 0.5), (-0.5, 0.5, 0.5), (0.5, 0.5, 0.5),
                        (-0.5, 0.5, -0.5), (0.5, 0.5, -0.5), (-0.5, -0.5, -0.5), (0.5, -0.5, -0.5)]
    uniform token subdivisionScheme = "none"
    rel material:binding = </Looks/Red>
    def GeomSubset "Top" (prepend apiSchemas = ["MaterialBindingAPI"]) {
        uniform token elementType = "face"
        uniform token familyName = "materialBind"
        int[] indices = [1, 4]
        rel material:binding = </Looks/Blue>
    }
}
'''
POSITIONS = [(-4, 0, 0), (-2, 1, 0), (0, 0, -1), (2, -1, 0), (4, 0, 1)]


def _instanced_stage(folder):
    body = LOOKS + CAMERA_LIGHT + f'''
def PointInstancer "Field" {{
    rel prototypes = [</Field/Protos/Box>, </Field/Protos/Ball>]
    int[] protoIndices = [0, 1, 0, 1, 0]
    point3f[] positions = {POSITIONS}
    quath[] orientations = [(1, 0, 0, 0), (0.9239, 0, 0.3827, 0), (1, 0, 0, 0), (1, 0, 0, 0),
                            (0.7071, 0.7071, 0, 0)]
    float3[] scales = [(1, 1, 1), (0.5, 0.5, 0.5), (1, 2, 1), (1, 1, 1), (1.5, 1.5, 1.5)]
    int64[] invisibleIds = [3]
    def Scope "Protos" {{
        def Xform "Box" {{
            float xformOp:rotateY = 20
            uniform token[] xformOpOrder = ["xformOp:rotateY"]
{CUBE_MESH}
        }}
        def Sphere "Ball" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
            double radius = 0.6
            rel material:binding = </Looks/Blue>
        }}
    }}
}}
class Xform "_Proto" {{
    def Xform "Inner" {{ {CUBE_MESH} }}
}}
def Xform "Rig" (instanceable = true
    prepend references = </_Proto>) {{
    double3 xformOp:translate = (0, 3, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
def Xform "Rig2" (instanceable = true
    prepend references = </_Proto>) {{
    double3 xformOp:translate = (3, 3, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
'''
    return write_stage(folder, body, "instanced.usda")


def _flat_stage(folder):
    """The same picture with every instance written out as its own prim."""
    from pxr import Gf

    quats = [(1, 0, 0, 0), (0.9239, 0, 0.3827, 0), (1, 0, 0, 0), (1, 0, 0, 0), (0.7071, 0.7071, 0, 0)]
    scales = [(1, 1, 1), (0.5, 0.5, 0.5), (1, 2, 1), (1, 1, 1), (1.5, 1.5, 1.5)]
    parts = []
    for i, (pos, q, s) in enumerate(zip(POSITIONS, quats, scales, strict=True)):
        if i == 3:
            continue  # invisibleIds
        q = [float(v) for v in np.float16(q)]  # the instancer's orientations are quath
        rot = Gf.Rotation(Gf.Quatd(q[0], Gf.Vec3d(*q[1:])).GetNormalized())
        m = Gf.Matrix4d().SetScale(Gf.Vec3d(*s)) * Gf.Matrix4d().SetRotate(rot) * \
            Gf.Matrix4d().SetTranslate(Gf.Vec3d(*pos))
        rows = ", ".join("(" + ", ".join(repr(float(v)) for v in row) + ")" for row in m)
        inner = (f'def Xform "Spin" {{\n float xformOp:rotateY = 20\n uniform token[] xformOpOrder '
                 f'= ["xformOp:rotateY"]\n{CUBE_MESH}\n}}') if i % 2 == 0 else \
            'def Sphere "Ball" (prepend apiSchemas = ["MaterialBindingAPI"]) {\n double radius = 0.6\n' \
            ' rel material:binding = </Looks/Blue>\n}'
        parts.append(f'def Xform "I{i}" {{\n matrix4d xformOp:transform = ({rows})\n uniform token[] '
                     f'xformOpOrder = ["xformOp:transform"]\n{inner}\n}}')
    for name, x in (("Rig", 0), ("Rig2", 3)):
        parts.append(f'def Xform "{name}" {{\n double3 xformOp:translate = ({x}, 3, 0)\n uniform token[] '
                     f'xformOpOrder = ["xformOp:translate"]\n def Xform "Inner" {{ {CUBE_MESH} }}\n}}')
    return write_stage(folder, LOOKS + CAMERA_LIGHT + "\n".join(parts), "flat.usda")


def _scene(path):
    stage = open_stage(str(path))
    return extract_scene(stage, resolve_time(stage, None), stage_path=str(path))


def test_instances_are_not_copied(stage_dir):
    scene = _scene(_instanced_stage(stage_dir))
    counts = {m.path: m.instances.shape[0] for m in scene.meshes}
    # one mesh per prototype: 3 visible boxes or balls from the instancer, 2 scenegraph instances
    assert counts["/Field/Protos/Box/Box"] == 3  # ids 0, 2 and 4
    assert counts["/Field/Protos/Ball"] == 1  # id 1 (id 3 is invisible)
    rig = [path for path in counts if path.endswith("/Inner/Box")]
    assert len(rig) == 1 and counts[rig[0]] == 2


def test_instanced_render_equals_flat_render(render_to, stage_dir):
    inst, m1 = render_to(_instanced_stage(stage_dir), resolution="160x90")
    flat, m2 = render_to(_flat_stage(stage_dir), resolution="160x90")
    a = channels_by_name(inst / "beauty.exr", ("R", "G", "B", "A"))
    b = channels_by_name(flat / "beauty.exr", ("R", "G", "B", "A"))
    assert (a[..., 3] > 0).mean() > 0.05
    # the instancer's half-precision quaternions may move a silhouette pixel or two, and the
    # soft shadows of what they turn by thousandths of the peak (measured: one silhouette pixel
    # at 0.65, ten shadow pixels at 1.3e-3 to 4.1e-3 of the peak)
    differs = np.abs(a - b).max(axis=-1) > 5e-3 * a.max()
    assert differs.sum() <= 8
    assert m1["scene"]["triangles"] == m2["scene"]["triangles"]
    # both materials of the GeomSubset show: red sides and blue tops
    rgb = a[..., :3][a[..., 3] > 0]
    assert ((rgb[:, 0] > 2 * rgb[:, 2]).mean() > 0.05) and ((rgb[:, 2] > 2 * rgb[:, 0]).mean() > 0.05)


def test_geom_subsets_split_groups(stage_dir):
    scene = _scene(_flat_stage(stage_dir))
    box = next(m for m in scene.meshes if m.path == "/Rig/Inner/Box")
    names = [scene.materials[g.material].path for g in box.groups]
    assert sorted(names) == ["/Looks/Blue", "/Looks/Red"]
    assert sum(g.count for g in box.groups) == 12
    blue = next(g for g in box.groups if scene.materials[g.material].path == "/Looks/Blue")
    assert blue.count == 4  # faces 1 and 4, two triangles each


@pytest.mark.parametrize("shape, volume", [
    (sphere(1.0), 4 / 3 * np.pi), (cube(2.0), 8.0), (cylinder(1.0, 2.0), 2 * np.pi),
    (cone(1.0, 2.0), 2 * np.pi / 3), (capsule(0.5, 1.0), np.pi * 0.25 + 4 / 3 * np.pi * 0.125),
])
def test_implicit_shapes_are_closed_and_outward(shape, volume):
    p = shape.positions.astype(np.float64)[shape.indices]
    enclosed = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6
    assert enclosed == pytest.approx(volume, rel=3e-3)  # positive: triangles face outward
    np.testing.assert_allclose(np.linalg.norm(shape.normals, axis=1), 1.0, atol=1e-5)


def test_implicit_attributes_and_axis(stage_dir):
    body = '''
def Cylinder "C" {
    double radius = 0.5
    double height = 3
    uniform token axis = "X"
}
def Cone "K" {
    double radius = 1
    double height = 2
    uniform token axis = "Y"
    double3 xformOp:translate = (0, 0, 5)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Plane "P" {
    double width = 4
    double length = 2
    uniform token axis = "Y"
    double3 xformOp:translate = (0, 0, -5)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Capsule "Cap" {
    double radius = 0.25
    double height = 1
    double3 xformOp:translate = (5, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
'''
    scene = _scene(write_stage(stage_dir, body))
    by = {m.path: m for m in scene.meshes}
    np.testing.assert_allclose(by["/C"].positions.min(0), [-1.5, -0.5, -0.5], atol=1e-6)
    np.testing.assert_allclose(by["/K"].positions.max(0), [1, 1, 1], atol=1e-6)
    assert by["/K"].positions[np.argmax(by["/K"].positions[:, 1])][[0, 2]] == pytest.approx([0, 0])
    np.testing.assert_allclose(by["/P"].positions.max(0), [1, 0, 2], atol=1e-6)
    assert by["/P"].double_sided  # UsdGeomPlane's doubleSided fallback is true
    np.testing.assert_allclose(by["/Cap"].positions.max(0), [0.25, 0.25, 0.75], atol=1e-6)
    assert plane(1, 1).indices.shape == (2, 3)


def test_purposes(stage_dir):
    body = '''
def Xform "R" {
    uniform token purpose = "render"
    def Cube "A" {}
}
def Xform "P" {
    uniform token purpose = "proxy"
    def Cube "B" {}
}
def Cube "C" {}
'''
    path = write_stage(stage_dir, body)
    stage = open_stage(str(path))
    default = extract_scene(stage, resolve_time(stage, None))
    assert sorted(m.path for m in default.meshes) == ["/C", "/R/A"]
    proxy = extract_scene(stage, resolve_time(stage, None), purposes=("proxy",))
    assert sorted(m.path for m in proxy.meshes) == ["/C", "/P/B"]


def test_nested_point_instancers_multiply(stage_dir):
    body = '''
def PointInstancer "Outer" {
    rel prototypes = [</Outer/Protos/Row>]
    int[] protoIndices = [0, 0]
    point3f[] positions = [(0, 0, 0), (0, 10, 0)]
    def Scope "Protos" {
        def PointInstancer "Row" {
            rel prototypes = [</Outer/Protos/Row/Protos/Dot>]
            int[] protoIndices = [0, 0, 0]
            point3f[] positions = [(0, 0, 0), (2, 0, 0), (4, 0, 0)]
            def Scope "Protos" {
                def Cube "Dot" {
                    double size = 1
                }
            }
        }
    }
}
'''
    scene = _scene(write_stage(stage_dir, body))
    (dot,) = scene.meshes
    origins = np.round(dot.instances[:, 3, :3], 6)
    assert sorted(map(tuple, origins)) == [(x, y, 0.0) for x in (0, 2, 4) for y in (0, 10)]


def test_material_bound_on_instance_roots_reaches_prototype_meshes(render_to, stage_dir):
    body = LOOKS + CAMERA_LIGHT + '''
class Xform "_Thing" {
    def Cube "Box" {
        double size = 1.5
    }
}
def Xform "RedOne" (instanceable = true
    prepend references = </_Thing>
    prepend apiSchemas = ["MaterialBindingAPI"]) {
    rel material:binding = </Looks/Red>
    double3 xformOp:translate = (-2, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Xform "BlueOne" (instanceable = true
    prepend references = </_Thing>
    prepend apiSchemas = ["MaterialBindingAPI"]) {
    rel material:binding = </Looks/Blue>
    double3 xformOp:translate = (2, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Xform "RedTwo" (instanceable = true
    prepend references = </_Thing>
    prepend apiSchemas = ["MaterialBindingAPI"]) {
    rel material:binding = </Looks/Red>
    double3 xformOp:translate = (0, 2.5, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
'''
    stage = write_stage(stage_dir, body)
    scene = _scene(stage)
    by_material = {scene.materials[m.groups[0].material].path: m.instances.shape[0]
                   for m in scene.meshes}
    assert by_material == {"/Looks/Red": 2, "/Looks/Blue": 1}  # one mesh per material
    out, _ = render_to(stage, resolution="96x54", pipeline="deferred_basic")
    albedo = channels_by_name(out / "albedo.exr", ("R", "G", "B"))
    covered = albedo.max(-1) > 0
    left = albedo[:, :40][covered[:, :40]].mean(0)
    right = albedo[:, 56:][covered[:, 56:]].mean(0)
    assert left[0] > 3 * left[2] and right[2] > 3 * right[0]


def _labelled_stage(folder, name: str, order: str):
    """Two PointInstancers and two native instances under /World, walked in authored order or
    in ``order`` (a ``reorder nameChildren`` statement: the same prims, another traversal)."""
    box = ('def Cube "Box" (prepend apiSchemas = ["MaterialBindingAPI"]) {\n double size = 0.5\n'
           ' rel material:binding = </Looks/Red>\n}')
    instancers = "".join(f'''
    def PointInstancer "{name}" {{
        rel prototypes = [</World/{name}/Protos/Box>]
        int[] protoIndices = [{", ".join("0" * count)}]
        point3f[] positions = [{", ".join(f"({k}, {y}, 0)" for k in range(count))}]
        def Scope "Protos" {{
{box}
        }}
    }}''' for name, count, y in (("Zed", 3, 0), ("Alpha", 2, 2)))
    rigs = "".join(f'''
    def Xform "{name}" (instanceable = true
        prepend references = </Proto>
    ) {{
        double3 xformOp:translate = ({x}, 4, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }}''' for name, x in (("Rig_B", 0), ("Rig_A", 2)))
    body = LOOKS + CAMERA_LIGHT + f'class Xform "Proto" {{\n{box}\n}}\n' + \
        f'def Xform "World" {{\n    {order}{instancers}{rigs}\n}}\n'
    return write_stage(folder, body, name)


def _instance_ids(path) -> dict[str, int]:
    scene = _scene(path)
    return {scene.instance_labels.name(int(label)): int(label)
            for mesh in scene.meshes for label in mesh.instance_labels if label >= 0}


def test_instance_ids_follow_paths_not_the_walk(stage_dir):
    """The walk meets Zed, Alpha, then the native instances (or, reordered, Rig_A, Alpha, Rig_B,
    Zed); either way the IDs number the instances in path order."""
    walked = _instance_ids(_labelled_stage(stage_dir, "walked.usda", ""))
    reordered = _instance_ids(_labelled_stage(stage_dir, "reordered.usda",
                                              'reorder nameChildren = ["Rig_A", "Alpha", "Rig_B", "Zed"]'))
    expected = ["/World/Alpha[0]", "/World/Alpha[1]", "/World/Rig_A", "/World/Rig_B",
                "/World/Zed[0]", "/World/Zed[1]", "/World/Zed[2]"]
    assert walked == reordered == {name: k for k, name in enumerate(expected)}
