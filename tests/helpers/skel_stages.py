"""Skinned stages written on the fly: a two-joint arm (a strip along +x, bent at its elbow by a
SkelAnimation) and a blend shape with an inbetween, with answers that can be worked by hand."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from helpers.stages import write_stage

ELBOW = np.array([1.0, 0.0, 0.0])  # the elbow joint's bind position; the shoulder is at the origin
# the arm's points: a strip of four columns from x = 0 to 2, two rows (y = 0 and 0.2)
ARM_X = (0.0, 0.5, 1.0, 2.0)
ARM_POINTS = np.array([(x, y, 0.0) for y in (0.0, 0.2) for x in ARM_X])
# per point, the elbow's weight (the shoulder has the rest): 0 before the elbow, a half on it,
# 1 past it
ELBOW_WEIGHT = np.array([0.0, 0.0, 0.5, 1.0] * 2)
# elbow angle about +z, degrees, at time codes 0, 1 and 2; the shoulder stays put
ELBOW_ANGLES = {0: 0.0, 1: 90.0, 2: 150.0}
# a blend shape lifting points 0 and 1 by 1 along z, with an inbetween at weight 0.5 lifting
# them by 0.25 (its offsets) instead of the 0.5 a linear shape would
SHAPE_POINTS = (0, 1)
SHAPE_WEIGHTS = {0: 0.0, 1: 0.25, 2: 0.75}


_IDENTITY = "( (1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1) )"
_AT_ELBOW = "( (1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (1, 0, 0, 1) )"  # a translation to it


def _vec(values) -> str:
    return "[" + ", ".join("(" + ", ".join(f"{v:.9g}" for v in row) + ")" for row in values) + "]"


def _quat_z(degrees: float) -> str:
    half = np.radians(degrees) / 2
    return f"({np.cos(half):.12g}, 0, 0, {np.sin(half):.12g})"


def arm_stage(folder: Path, method: str = "classicLinear", blend_shape: bool = False,
              skel_offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
              normals: bool = False, extra: str = "", name: str = "arm.usda") -> Path:
    """The arm, skinned by ``method`` (classicLinear or dualQuaternion); ``skel_offset``
    moves the SkelRoot (the skinned points follow it, the mesh's own transform does not
    count); ``blend_shape`` adds the lifting shape, animated by SHAPE_WEIGHTS; ``normals``
    authors +y normals per point; ``extra``: more prims (a camera), as usda text."""
    indices = ", ".join("0, 1" for _ in ARM_POINTS)
    weights = ", ".join(f"{1 - w:.9g}, {w:.9g}" for w in ELBOW_WEIGHT)
    rotations = ", ".join(f"{t}: [(1, 0, 0, 0), {_quat_z(a)}]" for t, a in ELBOW_ANGLES.items())
    shape_rel = shape_anim = shape_prim = ""
    if blend_shape:
        shape_rel = '''
            uniform token[] skel:blendShapes = ["lift"]
            rel skel:blendShapeTargets = </Arm/Strip/lift>'''
        shape_anim = '''
            uniform token[] blendShapes = ["lift"]
            float[] blendShapeWeights.timeSamples = {''' + ", ".join(
            f"{t}: [{w}]" for t, w in SHAPE_WEIGHTS.items()) + "}"
        shape_prim = f'''
            def BlendShape "lift" {{
                uniform vector3f[] offsets = {_vec([(0, 0, 1)] * len(SHAPE_POINTS))}
                uniform int[] pointIndices = {list(SHAPE_POINTS)}
                uniform vector3f[] inbetweens:half = {_vec([(0, 0, 0.25)] * len(SHAPE_POINTS))} (
                    weight = 0.5
                )
            }}'''
    normal_attr = "" if not normals else f'''
                normal3f[] normals = {_vec([(0, 1, 0)] * len(ARM_POINTS))} (
                    interpolation = "vertex"
                )'''
    body = extra + f'''
        def SkelRoot "Arm" (prepend apiSchemas = ["SkelBindingAPI"]) {{
            double3 xformOp:translate = {skel_offset}
            uniform token[] xformOpOrder = ["xformOp:translate"]
            def Skeleton "Skel" (prepend apiSchemas = ["SkelBindingAPI"]) {{
                uniform token[] joints = ["shoulder", "shoulder/elbow"]
                uniform matrix4d[] bindTransforms = [{_IDENTITY}, {_AT_ELBOW}]
                uniform matrix4d[] restTransforms = [{_IDENTITY}, {_AT_ELBOW}]
                rel skel:animationSource = </Arm/Skel/Anim>
                def SkelAnimation "Anim" {{
                    uniform token[] joints = ["shoulder", "shoulder/elbow"]
                    float3[] translations = [(0, 0, 0), (1, 0, 0)]
                    quatf[] rotations.timeSamples = {{{rotations}}}
                    half3[] scales = [(1, 1, 1), (1, 1, 1)]{shape_anim}
                }}
            }}
            def Mesh "Strip" (prepend apiSchemas = ["SkelBindingAPI"]) {{
                double3 xformOp:translate = (5, 5, 5)
                uniform token[] xformOpOrder = ["xformOp:translate"]
                int[] faceVertexCounts = [4, 4, 4]
                int[] faceVertexIndices = [0, 1, 5, 4, 1, 2, 6, 5, 2, 3, 7, 6]
                point3f[] points = {_vec(ARM_POINTS)}
                uniform token subdivisionScheme = "none"{normal_attr}
                uniform token primvars:skel:skinningMethod = "{method}"
                int[] primvars:skel:jointIndices = [{indices}] (
                    elementSize = 2
                    interpolation = "vertex"
                )
                float[] primvars:skel:jointWeights = [{weights}] (
                    elementSize = 2
                    interpolation = "vertex"
                )
                rel skel:skeleton = </Arm/Skel>{shape_rel}{shape_prim}
            }}
        }}
    '''
    return write_stage(folder, body, name)


def arm_by_hand(time: int, method: str) -> np.ndarray:
    """The arm's skinned points at ``time``: a point the elbow holds alone turns by the elbow's
    angle about the elbow; one shared half and half goes half way between its two poses (LBS)
    or turns by half the angle (DQS: both joints turn about the elbow's pivot)."""
    angle = np.radians(ELBOW_ANGLES[time])
    out = ARM_POINTS.copy()
    for i, w in enumerate(ELBOW_WEIGHT):
        rel = ARM_POINTS[i] - ELBOW
        if method == "dualQuaternion":
            a = angle * w
            out[i] = ELBOW + _turn(rel, a)
        else:
            out[i] = (1 - w) * ARM_POINTS[i] + w * (ELBOW + _turn(rel, angle))
    return out


def _turn(v: np.ndarray, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])


def shape_by_hand(time: int) -> np.ndarray:
    """The blend shape's lift of its points at ``time``: linear from 0 to the inbetween's
    0.25 at weight 0.5, then from 0.25 to the full shape's 1 at weight 1."""
    w = SHAPE_WEIGHTS[time]
    return 0.25 * w / 0.5 if w <= 0.5 else 0.25 + (1 - 0.25) * (w - 0.5) / 0.5


def features_stage(folder: Path, method: str = "classicLinear", name: str = "features.usda") -> Path:
    """What the arm leaves out, for comparison with usd-core: a three-joint chain animated in
    translation, rotation and uneven scale; a mesh naming its own joint order (``skel:joints``,
    a subset in another order) with a geom bind transform; and a rigidly bound mesh (one
    constant influence, on a joint it names)."""
    joints = '["root", "root/mid", "root/mid/tip"]'
    bind = [_IDENTITY, _AT_ELBOW, "( (1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (2, 0, 0, 1) )"]
    rest = [_IDENTITY, _AT_ELBOW, _AT_ELBOW]
    quats = {0: ((1, 0, 0, 0), (1, 0, 0, 0), (1, 0, 0, 0)),
             1: ((0.9238795, 0, 0.3826834, 0), (0.7071068, 0.7071068, 0, 0), (0.5, 0.5, 0.5, 0.5))}
    rotations = ", ".join(f"{t}: [" + ", ".join(f"({', '.join(map(str, q))})" for q in qs) + "]"
                          for t, qs in quats.items())
    points = [(x, y, z) for z in (0.0, 0.3) for y in (-0.2, 0.2) for x in (0.0, 0.8, 1.6, 2.4)]
    n = len(points)
    # per point, three influences, one on each of the mesh's joints (its order: tip, root, mid)
    rng = np.random.default_rng(3)
    weights = rng.uniform(0.1, 1.0, (n, 3))
    weights /= weights.sum(axis=1, keepdims=True)
    indices = ", ".join("0, 1, 2" for _ in range(n))
    flat_weights = ", ".join(f"{w:.6f}" for w in weights.ravel())
    geom_bind = "( (1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0.1, -0.2, 0.05, 1) )"
    # two strips of three quads, at z = 0 and z = 0.3
    faces = [i + s for s in (0, 8) for q in range(3) for i in (q, q + 1, q + 5, q + 4)]
    body = f'''
        def SkelRoot "Rig" (prepend apiSchemas = ["SkelBindingAPI"]) {{
            double3 xformOp:translate = (0, 1, 0)
            float xformOp:rotateY = 30
            uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateY"]
            def Skeleton "Skel" (prepend apiSchemas = ["SkelBindingAPI"]) {{
                uniform token[] joints = {joints}
                uniform matrix4d[] bindTransforms = [{", ".join(bind)}]
                uniform matrix4d[] restTransforms = [{", ".join(rest)}]
                rel skel:animationSource = </Rig/Skel/Anim>
                def SkelAnimation "Anim" {{
                    uniform token[] joints = {joints}
                    float3[] translations.timeSamples = {{0: [(0, 0, 0), (1, 0, 0), (1, 0, 0)],
                        1: [(0.2, 0.3, 0), (1, 0, 0), (1, 0.1, 0)]}}
                    quatf[] rotations.timeSamples = {{{rotations}}}
                    half3[] scales.timeSamples = {{0: [(1, 1, 1), (1, 1, 1), (1, 1, 1)],
                        1: [(1, 1, 1), (1.5, 0.7, 1), (1, 1, 2)]}}
                }}
            }}
            def Mesh "Skin" (prepend apiSchemas = ["SkelBindingAPI"]) {{
                int[] faceVertexCounts = [4, 4, 4, 4, 4, 4]
                int[] faceVertexIndices = {faces}
                point3f[] points = {_vec(points)}
                uniform token subdivisionScheme = "none"
                uniform token primvars:skel:skinningMethod = "{method}"
                uniform token[] skel:joints = ["root/mid/tip", "root", "root/mid"]
                matrix4d primvars:skel:geomBindTransform = {geom_bind}
                int[] primvars:skel:jointIndices = [{indices}] (
                    elementSize = 3
                    interpolation = "vertex"
                )
                float[] primvars:skel:jointWeights = [{flat_weights}] (
                    elementSize = 3
                    interpolation = "vertex"
                )
                rel skel:skeleton = </Rig/Skel>
            }}
            def Mesh "Rigid" (prepend apiSchemas = ["SkelBindingAPI"]) {{
                int[] faceVertexCounts = [4]
                int[] faceVertexIndices = [0, 1, 2, 3]
                point3f[] points = [(2, -0.1, 0), (2.5, -0.1, 0), (2.5, 0.1, 0), (2, 0.1, 0)]
                uniform token subdivisionScheme = "none"
                uniform token primvars:skel:skinningMethod = "{method}"
                uniform token[] skel:joints = ["root/mid/tip"]
                int[] primvars:skel:jointIndices = [0] (
                    elementSize = 1
                    interpolation = "constant"
                )
                float[] primvars:skel:jointWeights = [1] (
                    elementSize = 1
                    interpolation = "constant"
                )
                rel skel:skeleton = </Rig/Skel>
            }}
        }}
    '''
    return write_stage(folder, body, name)
