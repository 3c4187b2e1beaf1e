"""The camera light of a stage without lights, as Storm's (usdview, usdrecord): a point light at
the camera, giving Storm's irradiance (1) at the centre of the scene and falling off as
cos / d^2 around it."""

from __future__ import annotations

import numpy as np
import pytest
from helpers.stages import preview_material, write_stage

from usdrender.output.images import channels_by_name
from usdrender.scene import extract_scene, open_stage, resolve_time
from usdrender.scene.types import SPHERE

EYE = np.array([0.0, 0.0, 4.0])
ALBEDO = 0.5
# a 90-degree camera 4 units in front of a plane wider than the view: d runs from 4 to 6.9
STAGE = '''
def Camera "Cam" {
    float focalLength = 12
    float horizontalAperture = 24
    float verticalAperture = 24
    float2 clippingRange = (0.5, 100)
    double3 xformOp:translate = (0, 0, 4)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Mesh "Plane" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-6, -6, 0), (6, -6, 0), (6, 6, 0), (-6, 6, 0)]
    uniform token subdivisionScheme = "none"
    rel material:binding = </Looks/Matte>
}
def Scope "Looks" {''' + preview_material(
    # F0 = 0, and with the light at the eye H = V, so Schlick's Fresnel is 0: no specular at
    # all, and the diffuse is not dimmed by (1 - F)
    "Matte", diffuseColor=f"({ALBEDO}, {ALBEDO}, {ALBEDO})", useSpecularWorkflow=1,
    specularColor="(0, 0, 0)", roughness=1) + "}\n"


def test_the_headlight_is_a_point_at_the_camera(stage_dir):
    stage = open_stage(str(write_stage(stage_dir, STAGE)))
    scene = extract_scene(stage, resolve_time(stage, None))
    (light,) = scene.lights
    assert light.path == "<headlight>" and light.kind == SPHERE and light.radius == 0.0
    np.testing.assert_allclose(light.position, EYE)
    np.testing.assert_allclose(light.direction, (0, 0, -1))
    # Storm's irradiance 1 at the bounds' centre, the plane's middle, 4 units away
    assert light.radiant == pytest.approx(16.0)
    assert not light.shadow_enable


@pytest.mark.gl
@pytest.mark.parametrize("pipeline", ["deferred_basic", "forward"])
def test_headlight_falloff_on_a_plane_facing_the_camera_is_cos_over_d_squared(render_to, stage_dir,
                                                                             pipeline):
    # a cutoff far below what the plane receives: the light's range window stays at 1
    out, _ = render_to(write_stage(stage_dir, STAGE), pipeline=pipeline, resolution="32x32",
                       overrides=[f"{'lighting' if pipeline == 'deferred_basic' else 'forward'}"
                                  ".cutoff=1e-5", "aovs=[lighting, position]"])
    lit = channels_by_name(out / "lighting.exr", ("R", "G", "B"))
    position = channels_by_name(out / "position.exr", ("P.x", "P.y", "P.z"))
    to_eye = EYE - position
    d = np.linalg.norm(to_eye, axis=-1)
    cos = to_eye[..., 2] / d
    expected = ALBEDO / np.pi * 16.0 * cos / d**2  # Lambert under I = 16 W/sr
    assert d.min() < 4.1 and d.max() > 6.5  # the whole range of distances is seen
    np.testing.assert_allclose(lit, np.repeat(expected[..., None], 3, axis=-1), rtol=3e-3)
    # the middle of the frame gets Storm's irradiance, 1: a 0.5 Lambert surface reads 0.5 / pi
    # (the four middle pixels, an eighth of a unit off the axis, 0.997 of it)
    np.testing.assert_allclose(lit[15:17, 15:17], 0.997 * ALBEDO / np.pi, rtol=1e-3)
