"""The many-lights benchmark scene: a field of spheres and boxes (about 100k triangles) under
N coloured area lights (SphereLights, or a mix of sphere, rect, disk and cylinder lights) of
random positions, sizes, orientations and ranges, seeded and reproducible. Built straight into
a Scene (no USD round trip for 100,000 lights); ``save_usda`` writes the same scene as a stage
that ``usdrender render`` reads back to the same lights."""

from __future__ import annotations

import colorsys
import math

import numpy as np

from usdrender.errors import InputError
from usdrender.scene.implicit import cube, sphere
from usdrender.scene.lights import DEFAULT_CUTOFF
from usdrender.scene.types import CYLINDER, DISK, RECT, SPHERE, Camera, Group, LightSet, Material, Mesh, Scene

FIELD = 12.0  # the field spans [-FIELD, FIELD] in x and z (Y up)
GRID = 13  # GRID x GRID spheres, boxes in between
SPHERE_SEGMENTS = 24  # 576 triangles a sphere: 169 spheres + 144 boxes + ground = 99,650
RANGE = (1.0, 2.5)  # light ranges R (the cutoff sets each light's intensity from it)
HEIGHT = (0.2, 2.0)  # light heights above the ground
BULB = (0.03, 0.1)  # SphereLight radii, disk radii, half sizes of rects, cylinder lengths / 4
BYTES_PER_LIGHT = 128 + 8 * 36 + 64  # GPU row, numpy columns, list entries and slack
KINDS = {"sphere": SPHERE, "rect": RECT, "disk": DISK, "cylinder": CYLINDER}


def parse_kinds(text: str) -> list[str]:
    kinds = [k.strip() for k in text.split(",") if k.strip()]
    bad = [k for k in kinds if k not in KINDS]
    if bad or not kinds:
        raise InputError(f"--kinds {text}: expected some of {', '.join(KINDS)}")
    return kinds


def _look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Camera-to-world, USD row-vector convention, looking down -Z with +Y up."""
    back = eye - target
    back /= np.linalg.norm(back)
    right = np.cross([0.0, 1.0, 0.0], back)
    right /= np.linalg.norm(right)
    up = np.cross(back, right)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3], m[3, :3] = right, up, back, eye
    return m


def _mesh(path: str, arrays, translate: np.ndarray, material: int) -> Mesh:
    world = np.eye(4)
    world[3, :3] = translate
    return Mesh(path, arrays.positions, arrays.normals, arrays.uvs, arrays.colors, arrays.indices,
                world[None], (Group(0, int(arrays.indices.shape[0]), material),))


def field_meshes(rng: np.random.Generator) -> tuple[list[Mesh], list[Material]]:
    materials = [Material("<fallback>")]
    for i in range(6):
        materials.append(Material(f"/Looks/M{i}", diffuse_color=tuple(rng.uniform(0.3, 0.9, 3)),
                                  roughness=float(rng.uniform(0.25, 0.8)),
                                  metallic=1.0 if i == 5 else 0.0))
    ground = cube(1.0)
    ground.positions = ground.positions * np.array([2 * FIELD, 0.02, 2 * FIELD], np.float32)
    meshes = [_mesh("/Field/Ground", ground, np.array([0.0, -0.01, 0.0]), 1)]
    step = 2 * FIELD / GRID
    centres = (np.arange(GRID) + 0.5) * step - FIELD
    for i, x in enumerate(centres):
        for j, z in enumerate(centres):
            r = float(rng.uniform(0.3, 0.7))
            meshes.append(_mesh(f"/Field/Ball_{i}_{j}", sphere(r, SPHERE_SEGMENTS),
                                np.array([x, r, z]), int(rng.integers(1, 7))))
            if i + 1 < GRID and j + 1 < GRID:
                s = float(rng.uniform(0.3, 0.8))
                meshes.append(_mesh(f"/Field/Box_{i}_{j}", cube(s),
                                    np.array([x + step / 2, s / 2, z + step / 2]),
                                    int(rng.integers(1, 7))))
    return meshes, materials


def field_lights(count: int, rng: np.random.Generator, cutoff: float,
                 kinds: tuple[str, ...] = ("sphere",)) -> LightSet:
    """Lights whose intensity puts their range (at ``cutoff``) in RANGE; with several kinds,
    light i is of kind i mod len(kinds). Rects, disks and cylinders face down, tilted by up to
    60 degrees, and turned at random about the vertical."""
    position = np.stack([rng.uniform(-FIELD, FIELD, count), rng.uniform(*HEIGHT, count),
                         rng.uniform(-FIELD, FIELD, count)], axis=1)
    reach = rng.uniform(*RANGE, count)
    hue, sat = rng.uniform(0.0, 1.0, count), rng.uniform(0.4, 1.0, count)
    color = np.array(np.vectorize(colorsys.hsv_to_rgb)(hue, sat, 1.0)).T  # max channel 1
    size = rng.uniform(*BULB, count)
    kind = np.array([KINDS[kinds[i % len(kinds)]] for i in range(count)], np.int32)
    # local frames: -Z (the emission) down and tilted, X and Y across
    tilt, turn = rng.uniform(0.0, math.pi / 3, count), rng.uniform(0.0, 2 * math.pi, count)
    z = np.stack([np.sin(tilt) * np.cos(turn), np.cos(tilt), np.sin(tilt) * np.sin(turn)], 1)
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(z, x)
    half = np.where(kind == CYLINDER, 2.0 * size, size)
    axis_u = x * half[:, None]
    axis_v = y * np.where(kind == RECT, 0.6 * size, size)[:, None]
    radius = np.where((kind == SPHERE) | (kind == CYLINDER), np.where(kind == CYLINDER, 0.3, 1.0) * size,
                      0.0)
    return LightSet([f"/Lights/L{i}" for i in range(count)], kind, color, cutoff * reach**2,
                    position, -z, radius, axis_u, axis_v)


def light_field(count: int, seed: int = 1, cutoff: float = DEFAULT_CUTOFF,
                kinds: tuple[str, ...] | list[str] = ("sphere",), shadows: bool = False) -> Scene:
    """``shadows``: whether the lights cast (ShadowAPI); off by default, since the field
    measures light culling and its bulbs sit among the balls and boxes."""
    rng = np.random.default_rng(seed)
    meshes, materials = field_meshes(rng)
    lights = field_lights(count, np.random.default_rng([seed, count]), cutoff, tuple(kinds))
    lights.shadow_enable[:] = float(shadows)
    camera = Camera("/Camera", _look_at(np.array([0.0, 7.0, 14.0]), np.array([0.0, 0.0, -4.0])),
                    focal_length=24.0, horizontal_aperture=36.0, vertical_aperture=20.25,
                    near=0.1, far=200.0)
    lo = np.array([-FIELD, -0.02, -FIELD])
    hi = np.array([FIELD, 1.4, FIELD])
    return Scene(meshes, materials, lights, camera, (lo, hi),
                 {"stage": f"<light field: {count} lights, seed {seed}>", "time": "default",
                  "up_axis": "Y", "meters_per_unit": 1.0})


def as_point_lights(scene: Scene) -> Scene:
    """The same field with every light a point (a SphereLight of radius 0) where it was, of the
    same colour and power, so of the same range: what an area light's cost per light and pixel
    is measured against (``bench lights``)."""
    lights = scene.lights
    lights.kind[:] = SPHERE
    lights.radius[:] = 0.0
    lights.axis_u[:] = 0.0
    lights.axis_v[:] = 0.0
    return scene


def save_usda(scene: Scene, path: str) -> None:
    """The scene as a .usda stage (meshes, UsdPreviewSurface materials, SphereLights, camera)."""
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade, Vt

    stage = Usd.Stage.CreateNew(path)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    shaders = []
    for m in scene.materials[1:]:
        mat = UsdShade.Material.Define(stage, m.path)
        shader = UsdShade.Shader.Define(stage, m.path + "/Surface")
        shader.CreateIdAttr("UsdPreviewSurface")
        shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*m.diffuse_color))
        shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(m.roughness)
        shader.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(m.metallic)
        mat.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
        shaders.append(mat)
    for mesh in scene.meshes:
        prim = UsdGeom.Mesh.Define(stage, mesh.path)
        prim.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(mesh.positions))
        prim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)  # keep the authored normals
        prim.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(mesh.normals))
        prim.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
        prim.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(
            np.full(mesh.indices.shape[0], 3, np.int32)))
        prim.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(mesh.indices.reshape(-1).astype(np.int32)))
        prim.AddTranslateOp().Set(Gf.Vec3d(*mesh.world[3, :3]))
        UsdShade.MaterialBindingAPI.Apply(prim.GetPrim()).Bind(shaders[mesh.groups[0].material - 1])
    from usdrender.scene.lights import projected_area

    lights = scene.lights
    area = projected_area(lights)
    for i, p in enumerate(lights.paths):
        kind = int(lights.kind[i])
        u, v = lights.axis_u[i], lights.axis_v[i]
        hu, hv = float(np.linalg.norm(u)), float(np.linalg.norm(v))
        if kind == SPHERE:
            light = UsdLux.SphereLight.Define(stage, p)
            light.CreateRadiusAttr(float(lights.radius[i]))
        elif kind == RECT:
            light = UsdLux.RectLight.Define(stage, p)
            light.CreateWidthAttr(2 * hu)
            light.CreateHeightAttr(2 * hv)
        elif kind == DISK:
            light = UsdLux.DiskLight.Define(stage, p)
            light.CreateRadiusAttr(hu)
        else:
            light = UsdLux.CylinderLight.Define(stage, p)
            light.CreateLengthAttr(2 * hu)
            light.CreateRadiusAttr(float(lights.radius[i]))
        light.CreateIntensityAttr(float(lights.radiant[i] / area[i]))  # I = L * projected area
        light.CreateColorAttr(Gf.Vec3f(*lights.color[i]))
        if not lights.shadow_enable[i]:
            UsdLux.ShadowAPI.Apply(light.GetPrim()).CreateShadowEnableAttr(False)
        frame = np.eye(4)
        frame[0, :3] = u / hu if hu > 0 else (1, 0, 0)
        frame[1, :3] = v / hv if hv > 0 else (0, 1, 0)
        frame[2, :3] = -lights.direction[i]
        frame[3, :3] = lights.position[i]
        light.AddTransformOp().Set(Gf.Matrix4d(frame.tolist()))
    cam = scene.camera
    camera = UsdGeom.Camera.Define(stage, cam.path)
    camera.CreateFocalLengthAttr(cam.focal_length)
    camera.CreateHorizontalApertureAttr(cam.horizontal_aperture)
    camera.CreateVerticalApertureAttr(cam.vertical_aperture)
    camera.CreateClippingRangeAttr(Gf.Vec2f(cam.near, cam.far))
    camera.AddTransformOp().Set(Gf.Matrix4d(cam.world.tolist()))
    stage.GetRootLayer().Save()
