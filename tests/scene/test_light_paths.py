"""The light loops' code paths a scene needs (usdrender.scene.features.light_paths): exactly the
kinds, shaping and lobes its lights and materials use, so the programs leave out the rest."""

import dataclasses

from usdrender.bench.many_lights import as_point_lights, light_field
from usdrender.scene.features import (
    ALL_PATHS,
    PATH_COAT,
    PATH_CYLINDER,
    PATH_DISK,
    PATH_IES,
    PATH_POINT,
    PATH_RECT,
    PATH_SHAPING,
    PATH_SPHERE,
    PATH_WEIGHTED,
    SceneFeatures,
    light_paths,
    scene_features,
)


def test_each_kind_in_the_field_and_only_those_get_their_path():
    assert light_paths(light_field(20, kinds=("sphere",))) == PATH_SPHERE
    assert light_paths(light_field(20, kinds=("rect", "disk"))) == PATH_RECT | PATH_DISK
    mixed = light_field(40, kinds=("sphere", "rect", "disk", "cylinder"))
    assert light_paths(mixed) == PATH_SPHERE | PATH_RECT | PATH_DISK | PATH_CYLINDER


def test_the_bench_fields_point_lights_keep_its_layout():
    """bench lights' point-light field (as_point_lights): the lights where they were, of the
    same colour and power, every one a point."""
    field = light_field(30, seed=4, kinds=("sphere", "rect", "disk", "cylinder"))
    assert light_paths(field) == PATH_SPHERE | PATH_RECT | PATH_DISK | PATH_CYLINDER
    columns = {c: getattr(field.lights, c).tolist() for c in ("position", "color", "radiant")}
    points = as_point_lights(field)
    assert light_paths(points) == PATH_POINT
    assert {c: getattr(points.lights, c).tolist() for c in columns} == columns


def test_points_shaping_multipliers_and_clearcoat_add_their_paths():
    scene = light_field(6, kinds=("sphere",))
    lights = scene.lights
    lights.radius[0] = 0.0  # a point
    lights.cone[1] = (0.5, 0.4)
    lights.specular[2] = 0.5
    scene.materials[0] = dataclasses.replace(scene.materials[0], clearcoat=1.0)
    assert light_paths(scene) == PATH_POINT | PATH_SPHERE | PATH_SHAPING | PATH_WEIGHTED | PATH_COAT
    lights.ies[3] = 0
    assert light_paths(scene) & (PATH_IES | PATH_SHAPING) == PATH_IES | PATH_SHAPING


def test_features_made_without_a_scene_keep_every_path():
    assert SceneFeatures().light_paths == ALL_PATHS


def test_only_a_shadowed_cylinder_light_asks_for_the_tubes_shadow_code():
    """TUBE_SHADOWS (the back-projection, shaders/common/shadows.glsl) is compiled only for a
    scene where a CylinderLight casts: not for casting lights of other kinds, nor for a tube
    whose shadows are off."""
    def tubes(kinds, shadows, cast_tube=True):
        scene = light_field(8, kinds=kinds, shadows=shadows)
        if not cast_tube:
            from usdrender.scene.types import CYLINDER

            scene.lights.shadow_enable[scene.lights.kind == CYLINDER] = 0.0
        return scene_features(scene, draws_transparent=True).shadowed_tubes

    assert tubes(("sphere", "cylinder"), shadows=True)
    assert not tubes(("sphere", "rect", "disk"), shadows=True)
    assert not tubes(("sphere", "cylinder"), shadows=False)
    assert not tubes(("sphere", "cylinder"), shadows=True, cast_tube=False)
    assert SceneFeatures().shadowed_tubes  # without a scene, everything
