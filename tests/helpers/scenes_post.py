"""Small stages for the post-processing tests, written as usda text."""

from __future__ import annotations

import numpy as np

from helpers.stages import preview_material, write_stage


def look_at_camera(eye, target, focal: float = 24.0, aperture: float = 36.0,
                   vertical_aperture: float = 27.0) -> str:
    """A Camera prim at ``eye`` looking at ``target`` (Y up), as a row-vector matrix."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    back = eye - target
    back /= np.linalg.norm(back)
    right = np.cross([0.0, 1.0, 0.0], back)
    right /= np.linalg.norm(right)
    up = np.cross(back, right)
    rows = ", ".join(f"({a:.9f}, {b:.9f}, {c:.9f}, {d:.9f})" for a, b, c, d in
                     [(*right, 0), (*up, 0), (*back, 0), (*eye, 1)])
    return f'''
def Camera "Cam" {{
    float focalLength = {focal}
    float horizontalAperture = {aperture}
    float verticalAperture = {vertical_aperture}
    float2 clippingRange = (0.1, 100)
    matrix4d xformOp:transform = ({rows})
    uniform token[] xformOpOrder = ["xformOp:transform"]
}}
'''


def quad(name: str, corners, material: str | None = None) -> str:
    pts = ", ".join(f"({x}, {y}, {z})" for x, y, z in corners)
    binding = f"\n    rel material:binding = </Looks/{material}>" if material else ""
    api = ' (prepend apiSchemas = ["MaterialBindingAPI"])' if material else ""
    return f'''
def Mesh "{name}"{api} {{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [{pts}]
    uniform bool doubleSided = 1{binding}
}}
'''


def cube(name: str, center, size: float, material: str | None = None) -> str:
    binding = f"\n    rel material:binding = </Looks/{material}>" if material else ""
    api = ' (prepend apiSchemas = ["MaterialBindingAPI"])' if material else ""
    x, y, z = center
    return f'''
def Cube "{name}"{api} {{
    double size = {size}
    double3 xformOp:translate = ({x}, {y}, {z})
    uniform token[] xformOpOrder = ["xformOp:translate"]{binding}
}}
'''


SUN = '''
def DistantLight "Sun" {
    float inputs:intensity = 2
    bool inputs:normalize = true
    float3 xformOp:rotateXYZ = (-60, 30, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}
'''

# A room corner: floor y = 0 and walls x = 0, z = 0 (4 x 3 units), a unit box inside.
ROOM = 4.0
BOX_CENTER = (1.0, 0.5, 1.0)
BOX_SIZE = 1.0


def corner_stage(folder) -> object:
    r = ROOM
    body = (look_at_camera((4.6, 3.4, 4.6), (0.9, 0.6, 0.9)) + SUN
            + quad("Floor", [(0, 0, 0), (0, 0, r), (r, 0, r), (r, 0, 0)])
            + quad("WallX", [(0, 0, 0), (0, 3, 0), (0, 3, r), (0, 0, r)])
            + quad("WallZ", [(0, 0, 0), (r, 0, 0), (r, 3, 0), (0, 3, 0)])
            + cube("Box", BOX_CENTER, BOX_SIZE))
    return write_stage(folder, body)


def corner_boxes() -> list[tuple[np.ndarray, np.ndarray]]:
    """The corner scene as axis-aligned boxes (thin slabs for the floor and walls)."""
    r = ROOM
    half = BOX_SIZE / 2
    c = np.asarray(BOX_CENTER)
    return [(np.array([0, -1e-4, 0]), np.array([r, 0, r])),
            (np.array([-1e-4, 0, 0]), np.array([0, 3, r])),
            (np.array([0, 0, -1e-4]), np.array([r, 3, 0])),
            (c - half, c + half)]


def materials(**named: dict) -> str:
    return 'def Scope "Looks" {' + "".join(preview_material(n, **v) for n, v in named.items()) + "}\n"
