"""Shadows (docs/lights.md, Shadows) against geometry, not against themselves: the umbra of a
sphere under a small light against the analytic cone's section, a rect light's penumbra
against similar triangles, an unoccluded plane at 80 degrees against the same render
without shadows, a shadow stripe along a long floor across every cascade, ShadowAPI inputs,
the pipeline switch and the budget. Each compares the lit floor with shadows on against the
same stage's lighting with shadows off (or without the occluder)."""

import json
import math

import numpy as np
import pytest
from conftest import FLOOR_VIEW, preview_material, write_stage

DIFFUSE = ["lighting.shading_model=blinn_phong", "lighting.specular_strength=0",
           "lighting.cutoff=1e-6"]
LOOKS = 'def Scope "Looks" {' + preview_material("Floor", diffuseColor="(0.5, 0.5, 0.5)") + "}\n"
OFF = ["lighting.shadows.enable=false"]


def _ball(centre, radius) -> str:
    return f'''
def Sphere "Ball" {{
    double radius = {radius}
    double3 xformOp:translate = ({", ".join(f"{c:g}" for c in centre)})
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
'''


def _box(name: str, lo, hi) -> str:
    """An axis-aligned box as a mesh (outward faces)."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    pts = [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0),
           (x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)]
    faces = [0, 3, 2, 1, 4, 5, 6, 7, 0, 1, 5, 4, 2, 3, 7, 6, 1, 2, 6, 5, 0, 4, 7, 3]
    return f'''
def Mesh "{name}" {{
    int[] faceVertexCounts = [4, 4, 4, 4, 4, 4]
    int[] faceVertexIndices = {faces}
    point3f[] points = [{", ".join(f"({x:g}, {y:g}, {z:g})" for x, y, z in pts)}]
    uniform token subdivisionScheme = "none"
}}
'''


def _light(kind: str, name: str, attrs: str, translate=(0.0, 0.0, 0.0), rotate=(0.0, 0.0, 0.0),
           schemas: str = "") -> str:
    api = f' (prepend apiSchemas = ["{schemas}"])' if schemas else ""
    return f'''
def {kind} "{name}"{api} {{
{attrs}
    double3 xformOp:translate = ({", ".join(f"{float(c):.9g}" for c in translate)})
    float3 xformOp:rotateXYZ = ({", ".join(f"{float(c):.9g}" for c in rotate)})
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
}}
'''


def _sun(elevation: float, azimuth: float = 0.0, angle: float = 0.5, extra: str = "") -> str:
    """A normalized DistantLight (E = 3) travelling down at ``elevation`` degrees, towards +x
    turned by ``azimuth`` about +y."""
    attrs = (f"    float inputs:intensity = 3\n    bool inputs:normalize = 1\n"
             f"    float inputs:angle = {angle}\n{extra}")
    # -Z tilted down about x, then turned to +x about y
    return _light("DistantLight", "Sun", attrs, rotate=(-elevation, -90.0 + azimuth, 0.0))


def _sun_travel(elevation: float, azimuth: float = 0.0) -> np.ndarray:
    from pxr import Gf

    m = Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(1, 0, 0), -elevation)) * \
        Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(0, 1, 0), -90.0 + azimuth))
    return np.array(m.TransformDir(Gf.Vec3d(0, 0, -1)).GetNormalized())


def test_shadow_api_is_read_into_the_light_set_and_listed_by_info(stage_dir):
    import os
    import subprocess
    import sys

    from usdrender.scene import extract_scene, open_stage, resolve_time

    lights = (_light("SphereLight", "Soft", "    float inputs:radius = 0.1\n"
                     "    color3f inputs:shadow:color = (0.1, 0.2, 0.3)\n"
                     "    float inputs:shadow:distance = 4\n    float inputs:shadow:falloff = 1.5\n"
                     "    float inputs:shadow:falloffGamma = 2", schemas="ShadowAPI")
              + _light("RectLight", "NoCast", "    bool inputs:shadow:enable = 0")
              + _sun(45.0))
    path = write_stage(stage_dir, FLOOR_VIEW + LOOKS + lights)
    stage = open_stage(str(path))
    scene = extract_scene(stage, resolve_time(stage, None), stage_path=str(path))
    by_path = {p: i for i, p in enumerate(scene.lights.paths)}
    soft, no_cast, sun = by_path["/Soft"], by_path["/NoCast"], by_path["/Sun"]
    ls = scene.lights
    assert ls.shadow_enable.tolist() == [1.0 if i != no_cast else 0.0 for i in range(3)]
    np.testing.assert_allclose(ls.shadow_color[soft], (0.1, 0.2, 0.3), rtol=1e-6)
    assert (ls.shadow_distance[soft], ls.shadow_falloff[soft], ls.shadow_falloff_gamma[soft]) == (4, 1.5, 2)
    # the schema's fallbacks: black, no distance limit, no falloff, gamma 1
    assert ls.shadow_color[sun].tolist() == [0, 0, 0] and ls.shadow_distance[sun] == -1.0
    assert ls.shadow_falloff[sun] == -1.0 and ls.shadow_falloff_gamma[sun] == 1.0
    assert ls.angle[sun] == pytest.approx(math.radians(0.25))  # half of inputs:angle
    result = subprocess.run([sys.executable, "-m", "usdrender", "info", str(path), "--json"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    info = {x["path"]: x["shadow"] for x in json.loads(result.stdout)["lights"]}
    assert info["/NoCast"] == {"enable": False}
    assert info["/Soft"] == {"enable": True, "color": pytest.approx([0.1, 0.2, 0.3]), "distance": 4.0,
                             "falloff": 1.5, "falloff_gamma": 2.0}
    assert info["/Sun"]["distance"] is None and info["/Sun"]["color"] == [0, 0, 0]
    text = subprocess.run([sys.executable, "-m", "usdrender", "info", str(path)], capture_output=True,
                          text=True, timeout=120, env={**os.environ, "COLUMNS": "300"}).stdout
    assert "no shadows" in text and "distance 4, falloff 1.5 (gamma 2)" in text
