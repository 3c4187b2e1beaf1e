"""Write tools/cycles_scenes/*.usda, the eight lit stages tools/cycles_fidelity.py compares with
Cycles and Storm: one per kind of light issue 22 measures, each small (a few prims, constant
UsdPreviewSurface materials, which shared/tools/cycles_ref.py rebuilds exactly) and framed by a
square camera /World/cam whose view the geometry fills (Cycles' film is transparent: an empty
pixel would compare black with black).

    python tools/make_cycles_scenes.py [--out tools/cycles_scenes]

Metres, +Y up. Light levels put the brightest diffuse surfaces near 1 in linear Rec.709, so the
fidelity tool's fixed display transform (clip to [0, 1], sRGB) shows them unclipped.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "tools" / "cycles_scenes"

# name: (diffuseColor, roughness, metallic)
MATERIALS = {
    "white": ((0.7, 0.7, 0.7), 0.6, 0.0),
    "grey": ((0.5, 0.5, 0.5), 0.5, 0.0),
    "red": ((0.7, 0.06, 0.05), 0.7, 0.0),
    "blue": ((0.05, 0.1, 0.7), 0.7, 0.0),
    "glossy": ((0.6, 0.12, 0.1), 0.2, 0.0),
    "gold": ((0.95, 0.7, 0.35), 0.3, 1.0),
    "mirror": ((0.95, 0.95, 0.95), 0.05, 1.0),
}


class Builder:
    def __init__(self, path: Path, doc: str):
        self.stage = Usd.Stage.CreateNew(str(path))
        self.stage.GetRootLayer().documentation = doc
        UsdGeom.SetStageUpAxis(self.stage, UsdGeom.Tokens.y)
        UsdGeom.SetStageMetersPerUnit(self.stage, 1.0)
        world = UsdGeom.Xform.Define(self.stage, "/World")
        self.stage.SetDefaultPrim(world.GetPrim())
        self.looks: dict[str, UsdShade.Material] = {}

    def material(self, name: str) -> UsdShade.Material:
        if name not in self.looks:
            UsdGeom.Scope.Define(self.stage, "/World/Looks")
            colour, roughness, metallic = MATERIALS[name]
            mat = UsdShade.Material.Define(self.stage, f"/World/Looks/{name}")
            shader = UsdShade.Shader.Define(self.stage, f"/World/Looks/{name}/Surface")
            shader.CreateIdAttr("UsdPreviewSurface")
            shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*colour))
            shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(roughness)
            shader.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(metallic)
            mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
            self.looks[name] = mat
        return self.looks[name]

    def bind(self, prim, look: str) -> None:
        UsdShade.MaterialBindingAPI.Apply(prim).Bind(self.material(look))

    def quad(self, name: str, corners, look: str) -> None:
        """A one-sided quad whose front (the side its normal points to) sees the corners
        counter-clockwise."""
        mesh = UsdGeom.Mesh.Define(self.stage, f"/World/{name}")
        mesh.CreatePointsAttr([Gf.Vec3f(*c) for c in corners])
        mesh.CreateFaceVertexCountsAttr([4])
        mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        self.bind(mesh.GetPrim(), look)

    def box(self, name: str, lo, hi, look: str) -> None:
        """An axis-aligned box as one mesh of six quads facing out, each with its own four
        points, so that the normals a renderer makes from them are the faces' own (shared
        corners would round the box)."""
        (x0, y0, z0), (x1, y1, z1) = lo, hi
        pts = [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0),
               (x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)]
        faces = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 4, 7, 3), (1, 2, 6, 5), (0, 1, 5, 4), (3, 7, 6, 2)]
        mesh = UsdGeom.Mesh.Define(self.stage, f"/World/{name}")
        mesh.CreatePointsAttr([Gf.Vec3f(*pts[i]) for face in faces for i in face])
        mesh.CreateFaceVertexCountsAttr([4] * 6)
        mesh.CreateFaceVertexIndicesAttr(list(range(24)))
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        self.bind(mesh.GetPrim(), look)

    def floor(self, half: float, look: str = "white", name: str = "Floor") -> None:
        self.quad(name, [(-half, 0, -half), (-half, 0, half), (half, 0, half), (half, 0, -half)], look)

    def wall_z(self, name: str, z: float, half: float, height: float, look: str) -> None:
        """A wall across x at depth z, facing +z."""
        self.quad(name, [(-half, 0, z), (half, 0, z), (half, height, z), (-half, height, z)], look)

    def sphere(self, name: str, centre, radius: float, look: str) -> None:
        sphere = UsdGeom.Sphere.Define(self.stage, f"/World/{name}")
        sphere.CreateRadiusAttr(radius)
        sphere.AddTranslateOp().Set(Gf.Vec3d(*centre))
        self.bind(sphere.GetPrim(), look)

    def place(self, xformable, eye, target) -> None:
        """Local -Z from eye towards target, +Y as near up as it can be."""
        vertical = abs((Gf.Vec3d(*target) - Gf.Vec3d(*eye)).GetNormalized()[1]) > 0.99
        up = Gf.Vec3d(0, 0, -1) if vertical else Gf.Vec3d(0, 1, 0)
        view = Gf.Matrix4d().SetLookAt(Gf.Vec3d(*eye), Gf.Vec3d(*target), up)
        xformable.AddTransformOp().Set(view.GetInverse())

    def camera(self, eye, target, focal: float = 24.0) -> None:
        cam = UsdGeom.Camera.Define(self.stage, "/World/cam")
        cam.CreateFocalLengthAttr(focal)
        cam.CreateHorizontalApertureAttr(36.0)
        cam.CreateVerticalApertureAttr(36.0)
        cam.CreateClippingRangeAttr(Gf.Vec2f(0.05, 200.0))
        self.place(cam, eye, target)

    def light(self, schema, name: str, intensity: float, eye=None, target=None, **inputs):
        light = schema.Define(self.stage, f"/World/{name}")
        light.CreateIntensityAttr(intensity)
        for key, value in inputs.items():
            light.GetPrim().GetAttribute(f"inputs:{key}").Set(value)
        if eye is not None:
            self.place(light, eye, target)
        return light

    def save(self) -> None:
        self.stage.GetRootLayer().Save()


def room(b: Builder, x: float, z0: float, z1: float, height: float, looks: dict[str, str]) -> None:
    """The inward faces of a closed room from -x to x and z0 to z1; a face whose look is ""
    is left out (a doorway is cut by the caller)."""
    h = height
    faces = {"Floor": [(-x, 0, z0), (-x, 0, z1), (x, 0, z1), (x, 0, z0)],
             "Ceiling": [(-x, h, z0), (x, h, z0), (x, h, z1), (-x, h, z1)],
             "Back": [(-x, 0, z0), (x, 0, z0), (x, h, z0), (-x, h, z0)],
             "Front": [(x, 0, z1), (-x, 0, z1), (-x, h, z1), (x, h, z1)],
             "Left": [(-x, 0, z1), (-x, 0, z0), (-x, h, z0), (-x, h, z1)],
             "Right": [(x, 0, z0), (x, 0, z1), (x, h, z1), (x, h, z0)]}
    for name, corners in faces.items():
        if looks.get(name, "white"):
            b.quad(name, corners, looks.get(name, "white"))


def room_corner(b: Builder) -> None:
    # open at the top and at the front, where the camera is: a corner, not a closed box
    room(b, 2.0, -2.0, 2.5, 3.0, {"Left": "red", "Right": "blue", "Ceiling": "", "Front": ""})
    b.box("Block", (-0.9, 0, -1.2), (-0.1, 0.8, -0.4), "white")
    b.light(UsdLux.RectLight, "Light", 30.0, (0, 2.95, -0.3), (0, 0, -0.3), width=1.0, height=1.0)
    b.camera((0.6, 1.6, 2.3), (-0.6, 0.9, -2.0))


def softbox(b: Builder) -> None:
    b.floor(12.0, "grey")
    b.wall_z("Backdrop", -5.0, 12.0, 8.0, "grey")
    b.sphere("Glossy", (-0.75, 0.6, 0), 0.6, "glossy")
    b.sphere("Metal", (0.75, 0.6, 0), 0.6, "gold")
    b.light(UsdLux.RectLight, "Softbox", 10.0, (0, 2.6, 0.8), (0, 0, -0.3), width=2.0, height=1.0)
    b.camera((0, 1.1, 4.2), (0, 0.45, 0), focal=30.0)


def disk_spot(b: Builder) -> None:
    b.floor(8.0)
    b.wall_z("Back", -2.5, 8.0, 6.0, "white")
    b.sphere("Ball", (0.3, 0.45, -0.2), 0.45, "glossy")
    spot = b.light(UsdLux.DiskLight, "Spot", 150.0, (-0.4, 3.0, 0.8), (0.2, 0, -1.2), radius=0.25)
    shaping = UsdLux.ShapingAPI.Apply(spot.GetPrim())
    shaping.CreateShapingConeAngleAttr(32.0)
    shaping.CreateShapingConeSoftnessAttr(0.2)
    b.camera((0, 2.2, 3.6), (0, 0.5, -0.8))


def dome(b: Builder) -> None:
    b.floor(40.0, "grey")
    b.sphere("Diffuse", (-0.8, 0.5, 0), 0.5, "white")
    b.sphere("Mirror", (0.55, 0.5, 0.3), 0.5, "mirror")
    b.box("Block", (-0.2, 0, -1.2), (0.5, 0.7, -0.5), "red")
    sky = b.light(UsdLux.DomeLight, "Sky", 3.0)
    sky.CreateTextureFileAttr(Sdf.AssetPath("../../scenes/sky.exr"))
    sky.CreateTextureFormatAttr(UsdLux.Tokens.latlong)
    b.camera((0.3, 2.2, 3.3), (0, 0.0, -0.3))


def cylinder(b: Builder) -> None:
    b.floor(8.0)
    b.wall_z("Back", -2.5, 8.0, 6.0, "white")
    b.sphere("Occluder", (0, 0.9, 0), 0.35, "blue")
    b.box("Post", (0.9, 0, -0.6), (1.1, 1.2, -0.4), "white")
    tube = b.light(UsdLux.CylinderLight, "Tube", 40.0, radius=0.06, length=1.6)
    UsdGeom.Xformable(tube).AddTranslateOp().Set(Gf.Vec3d(0, 2.0, 0.2))
    b.camera((0.4, 2.0, 3.8), (0, 0.4, -0.4))


def sphere_light(b: Builder) -> None:
    b.floor(8.0)
    b.wall_z("Back", -2.5, 8.0, 6.0, "white")
    b.sphere("Glossy", (-0.6, 0.4, -0.3), 0.4, "glossy")
    b.sphere("Metal", (0.5, 0.35, 0.2), 0.35, "gold")
    b.box("Block", (-0.1, 0, -1.4), (0.5, 0.6, -0.8), "white")
    bulb = b.light(UsdLux.SphereLight, "Bulb", 70.0, radius=0.25)
    UsdGeom.Xformable(bulb).AddTranslateOp().Set(Gf.Vec3d(0.6, 1.8, 0.6))
    b.camera((0, 1.8, 3.4), (0, 0.4, -0.5))


def distant(b: Builder) -> None:
    b.floor(20.0)
    b.wall_z("Back", -3.0, 20.0, 8.0, "white")
    b.box("Pole", (-1.0, 0, -0.6), (-0.85, 2.0, -0.45), "white")
    b.sphere("Ball", (0.6, 0.5, 0), 0.5, "blue")
    b.light(UsdLux.DistantLight, "Sun", 2.5, (0, 0, 0), (0.9, -0.7, -0.35), angle=5.0, normalize=True)
    b.camera((0, 2.0, 4.5), (0, 0.5, -0.5))


def door(b: Builder) -> None:
    # a closed room whose left wall (x = -2) has a doorway 1 m wide and 2.2 m high
    room(b, 2.0, -2.0, 2.0, 3.0, {"Right": "blue", "Left": ""})
    b.quad("LeftNear", [(-2, 0, 2), (-2, 0, 0.5), (-2, 3, 0.5), (-2, 3, 2)], "white")
    b.quad("LeftFar", [(-2, 0, -0.5), (-2, 0, -2), (-2, 3, -2), (-2, 3, -0.5)], "white")
    b.quad("LeftTop", [(-2, 2.2, 0.5), (-2, 2.2, -0.5), (-2, 3, -0.5), (-2, 3, 0.5)], "white")
    b.light(UsdLux.DistantLight, "Sun", 4.0, (0, 0, 0), (1.0, -0.8, -0.25), angle=1.0, normalize=True)
    b.camera((1.8, 1.5, 1.8), (-1.0, 0.6, -0.6))


SCENES = {
    "room_corner": ("a room corner, red and blue walls, under a rect light", room_corner),
    "softbox": ("a rect-light softbox over a glossy and a metal sphere", softbox),
    "disk_spot": ("a shaped disk spot (cone 32 degrees, softness 0.2)", disk_spot),
    "dome": ("spheres under a textured dome (scenes/sky.exr)", dome),
    "cylinder": ("a cylinder light over an occluder", cylinder),
    "sphere_light": ("a sphere light over spheres", sphere_light),
    "distant": ("a distant light of angle 5 degrees", distant),
    "door": ("a room lit through a door by the sun", door),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for name, (doc, build) in SCENES.items():
        path = args.out / f"{name}.usda"
        path.unlink(missing_ok=True)
        builder = Builder(path, f"tools/cycles_fidelity.py: {doc}")
        build(builder)
        builder.save()
        print(path)


if __name__ == "__main__":
    main()
