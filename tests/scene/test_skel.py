"""UsdSkel: skinned meshes posed by their skeleton's animation (scene/skel.py, scene/skinning.py),
against hand-worked answers on a two-joint arm and against usd-core's own UsdSkel skinning."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers.assets import SHARED_ASSETS
from helpers.skel_stages import (
    ARM_POINTS,
    ELBOW_WEIGHT,
    SHAPE_POINTS,
    arm_by_hand,
    arm_stage,
    features_stage,
    shape_by_hand,
)
from helpers.stages import square_camera
from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt

from usdrender.output.images import channels_by_name
from usdrender.scene import meshes, skinning
from usdrender.scene.extract import extract_scene, open_stage
from usdrender.scene.mesh_cache import StaticMeshCache
from usdrender.scene.texture_files import TextureFiles

ELEPHANT = SHARED_ASSETS / "usd-wg" / "ElephantWithMonochord" / "SoC-ElephantWithMonochord.usdc"
OFFSET = (0.5, -0.25, 2.0)  # where the arm's SkelRoot is moved to


def _world(mesh) -> np.ndarray:
    """A mesh's (one instance's) vertices in world space."""
    p = np.c_[mesh.positions.astype(np.float64), np.ones(len(mesh.positions))]
    return (p @ mesh.instances[0])[:, :3]


def _arm(stage_path, time, cache=None):
    stage = open_stage(str(stage_path))
    scene = extract_scene(stage, Usd.TimeCode(time), mesh_cache=cache)
    (mesh,) = scene.meshes
    return mesh, scene


@pytest.mark.parametrize("method", ["classicLinear", "dualQuaternion"])
def test_arm_matches_the_hand_worked_pose(stage_dir, method):
    path = arm_stage(stage_dir, method, skel_offset=OFFSET)
    for time in (0, 1, 2):
        mesh, _ = _arm(path, time)
        # the skeleton's transform places the skinned points; the mesh's own (5, 5, 5) does not
        assert np.abs(_world(mesh) - (arm_by_hand(time, method) + OFFSET)).max() < 1e-5


def test_lbs_and_dqs_differ_where_the_arm_bends(stage_dir):
    """A point shared half and half sits on the chord under LBS and on the arc under DQS."""
    lbs, _ = _arm(arm_stage(stage_dir, "classicLinear", name="lbs.usda"), 2)
    dqs, _ = _arm(arm_stage(stage_dir, "dualQuaternion", name="dqs.usda"), 2)
    elbow = np.flatnonzero((ELBOW_WEIGHT == 0.5) & (ARM_POINTS[:, 1] > 0))  # off the pivot
    radius = np.linalg.norm(ARM_POINTS[elbow] - (1, 0, 0), axis=1)
    assert np.allclose(np.linalg.norm(dqs.positions[elbow] - (1, 0, 0), axis=1), radius, atol=1e-6)
    assert (np.linalg.norm(lbs.positions[elbow] - (1, 0, 0), axis=1) < radius * 0.8).all()


def test_blend_shape_with_an_inbetween(stage_dir):
    path = arm_stage(stage_dir, blend_shape=True)
    for time in (0, 1, 2):
        mesh, _ = _arm(path, time)
        expected = arm_by_hand(time, "classicLinear")
        expected[list(SHAPE_POINTS), 2] += shape_by_hand(time)  # the shoulder holds them still
        assert np.abs(mesh.positions - expected).max() < 1e-6
    assert shape_by_hand(1) == pytest.approx(0.125) and shape_by_hand(2) == pytest.approx(0.625)


def test_authored_normals_turn_with_the_arm(stage_dir):
    mesh, _ = _arm(arm_stage(stage_dir, normals=True), 1)  # the elbow at 90 degrees
    n = mesh.normals.astype(np.float64)
    h = np.sqrt(0.5)
    expected = {0.0: (0, 1, 0), 0.5: (-h, h, 0), 1.0: (-1, 0, 0)}
    for i, w in enumerate(ELBOW_WEIGHT):
        assert np.allclose(n[i], expected[w], atol=1e-6)


def _baked_world_points(stage: Usd.Stage, times: list[float]) -> dict:
    """usd-core's answer at animation samples: UsdSkel.BakeSkinning (skinning and blend
    shapes) on a flattened copy of the stage, each mesh's baked points in world space, by time
    and path (between samples the bake interpolates points, not the pose)."""
    out = {}
    for time in times:  # a copy each: a bake's cost is the samples in its interval
        baked = Usd.Stage.Open(stage.Flatten())
        assert UsdSkel.BakeSkinning(baked.Traverse(), Gf.Interval(time - 0.5, time + 0.5))
        for prim in baked.Traverse():
            if prim.IsA(UsdGeom.Mesh) and prim.HasAPI(UsdSkel.BindingAPI):
                mesh = UsdGeom.Mesh(prim)
                p = np.asarray(mesh.GetPointsAttr().Get(time), np.float64)
                world = np.asarray(mesh.ComputeLocalToWorldTransform(time))
                out[time, str(prim.GetPath())] = (np.c_[p, np.ones(len(p))] @ world)[:, :3]
    return out


def _skinned_world_points(stage: Usd.Stage, times: list[float]) -> dict:
    """usd-core's answer at any time, for meshes without blend shapes: the SkinningQuery's
    ComputeSkinnedPoints (skeleton space) taken to the world by the skeleton's transform."""
    cache = UsdSkel.Cache()
    out = {}
    for root in (p for p in stage.Traverse() if p.IsA(UsdSkel.Root)):
        cache.Populate(UsdSkel.Root(root), Usd.PrimDefaultPredicate)
        for binding in cache.ComputeSkelBindings(UsdSkel.Root(root), Usd.PrimDefaultPredicate):
            skel = cache.GetSkelQuery(binding.GetSkeleton())
            for time in times:
                xforms = skel.ComputeSkinningTransforms(time)
                world = np.asarray(UsdGeom.Xformable(skel.GetPrim()).ComputeLocalToWorldTransform(time))
                for target in binding.GetSkinningTargets():
                    assert not target.HasBlendShapes()
                    points = Vt.Vec3fArray(UsdGeom.Mesh(target.GetPrim()).GetPointsAttr().Get(time))
                    assert target.ComputeSkinnedPoints(xforms, points, time)
                    p = np.asarray(points, np.float64)
                    out[time, str(target.GetPrim().GetPath())] = (np.c_[p, np.ones(len(p))] @ world)[:, :3]
    return out


def _elephant_samples() -> list[float]:
    """Three of the elephant's animation samples (its sample times are not whole numbers)."""
    stage = Usd.Stage.Open(str(ELEPHANT))
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/SoC_ElephantWithMonochord/Object/Elefant/_anim"))
    samples = anim.GetRotationsAttr().GetTimeSamples()
    return [samples[100], samples[1000], samples[2500]]


@pytest.mark.parametrize("case", ["arm_lbs_blend_shape", "arm_dqs", "elephant",
                                  "elephant_between_samples", "arm_dqs_between_samples",
                                  "features_lbs", "features_dqs", "features_dqs_between_samples"])
def test_skinned_points_match_usd_core(stage_dir, case):
    if case.startswith("elephant"):
        path = ELEPHANT
    elif case.startswith("features"):
        path = features_stage(stage_dir, "dualQuaternion" if "dqs" in case else "classicLinear")
    else:
        method = "dualQuaternion" if case.startswith("arm_dqs") else "classicLinear"
        path = arm_stage(stage_dir, method, blend_shape=method == "classicLinear",
                         skel_offset=OFFSET)
    stage = open_stage(str(path))
    if case.endswith("between_samples"):
        times = [250.0, 1733.0] if case.startswith("elephant") else [0.25, 0.5, 0.75]
        reference = _skinned_world_points(stage, times)
    else:
        times = _elephant_samples() if case == "elephant" else [0.0, 1.0] if \
            case.startswith("features") else [0.0, 1.0, 2.0]
        reference = _baked_world_points(stage, times)
    cache = StaticMeshCache()
    cache.begin("stage")
    textures = TextureFiles()
    compared = 0
    for time in times:
        scene = extract_scene(stage, Usd.TimeCode(time), mesh_cache=cache, texture_files=textures)
        for mesh in scene.meshes:
            if (time, mesh.path) in reference:
                ref = reference[time, mesh.path]
                assert len(mesh.positions) == len(ref)  # per-point vertices on these stages
                assert np.abs(_world(mesh) - ref).max() < 1e-5, (time, mesh.path)
                compared += 1
    assert compared == len(reference) and compared >= len(times)


def _random_joints(rng, count: int, scaled: bool) -> list[Gf.Matrix4d]:
    out = []
    for _ in range(count):
        q = rng.normal(size=4)
        m = Gf.Matrix4d().SetRotate(Gf.Quatd(*(q / np.linalg.norm(q))))
        if scaled:
            m = Gf.Matrix4d().SetScale(Gf.Vec3d(*rng.uniform(0.5, 2.0, 3))) * m
        m.SetTranslateOnly(Gf.Vec3d(*rng.normal(size=3)))
        out.append(m)
    return out


@pytest.mark.parametrize("method", ["classicLinear", "dualQuaternion"])
def test_numpy_skinning_matches_usdskel_reference_functions(method):
    """Points and normals under joints that turn far (opposite quaternion hemispheres) and
    scale unevenly, four influences each, against UsdSkel.SkinPoints and SkinNormals."""
    rng = np.random.default_rng(7)
    xforms = _random_joints(rng, 6, scaled=True)
    n, k = 300, 4
    joints = rng.integers(0, 6, (n, k))
    weights = rng.uniform(size=(n, k)).astype(np.float32)
    weights /= weights.sum(axis=1, keepdims=True)
    points = rng.normal(size=(n, 3)).astype(np.float32)
    geom_bind = Gf.Matrix4d().SetScale(Gf.Vec3d(1, 2, 0.5))
    geom_bind.SetTranslateOnly(Gf.Vec3d(0.1, 0.2, 0.3))
    flat_joints, flat_weights = Vt.IntArray(joints.ravel().tolist()), Vt.FloatArray(weights.ravel().tolist())
    theirs = Vt.Vec3fArray.FromNumpy(points)
    assert UsdSkel.SkinPoints(method, geom_bind, Vt.Matrix4dArray(xforms), flat_joints,
                              flat_weights, k, theirs)
    skin_points = skinning.dqs_points if method == "dualQuaternion" else skinning.lbs_points
    ours = skin_points(points.astype(np.float64), np.array(geom_bind), np.array(xforms), joints,
                       weights.astype(np.float64))
    assert np.abs(ours - np.asarray(theirs)).max() < 1e-5

    def inverse_transpose(m) -> Gf.Matrix3d:
        return Gf.Matrix3d(*np.linalg.inv(np.array(m)[:3, :3]).T.ravel())

    theirs = Vt.Vec3fArray.FromNumpy(points)
    assert UsdSkel.SkinNormals(method, inverse_transpose(geom_bind),
                               Vt.Matrix3dArray([inverse_transpose(x) for x in xforms]),
                               flat_joints, flat_weights, k, theirs)
    theirs = np.asarray(theirs, np.float64)
    skin_normals = skinning.dqs_normals if method == "dualQuaternion" else skinning.lbs_normals
    ours = skin_normals(points.astype(np.float64), np.array(geom_bind), np.array(xforms), joints,
                        weights.astype(np.float64))
    assert np.abs(ours - theirs / np.linalg.norm(theirs, axis=1, keepdims=True)).max() < 1e-5


def test_a_frame_range_reads_the_skinned_mesh_once(stage_dir, monkeypatch):
    """Influences, offsets and the bind-pose mesh are read on the first frame; later frames
    ask USD only for the pose, and still move."""
    path = arm_stage(stage_dir, blend_shape=True)
    reads = []
    real_read = meshes._read
    monkeypatch.setattr(meshes, "_read", lambda mesh, *a, **k: reads.append(str(mesh.GetPath()))
                        or real_read(mesh, *a, **k))
    stage = open_stage(str(path))
    cache = StaticMeshCache()
    cache.begin("stage")
    poses = [extract_scene(stage, Usd.TimeCode(t), mesh_cache=cache).meshes[0].positions.copy()
             for t in (0, 1, 2)]
    assert reads == ["/Arm/Strip"]
    assert np.abs(poses[2] - arm_by_hand(2, "classicLinear")).max() > 0.1  # not the first pose
    assert np.abs(poses[1] - poses[0]).max() > 0.1 and np.abs(poses[2] - poses[1]).max() > 0.1


def test_info_counts_skeletons(stage_dir, capsys):
    from usdrender.info import print_info

    info = print_info(str(arm_stage(stage_dir, blend_shape=True)), as_json=True)
    assert info["skeletons"] == {"skeletons": ["/Arm/Skel"], "animations": ["/Arm/Skel/Anim"],
                                 "skinned_meshes": ["/Arm/Strip"],
                                 "methods": {"classicLinear": 1}, "blend_shapes": 1}
    assert json.loads(capsys.readouterr().out)["skeletons"]["skinned_meshes"] == ["/Arm/Strip"]


@pytest.mark.gl
def test_render_shows_the_arm_bending(render_to, stage_dir):
    """Frame 0 draws the arm straight along +x, frame 1 with its forearm turned up: the
    silhouette's top rises by about the forearm's length and its right end comes in as far."""
    camera = square_camera("(1, 0.5, 6)")
    out, _ = render_to(arm_stage(stage_dir, extra=camera), resolution="32x32", frames="0:1",
                       pipeline="deferred_basic")

    def box(frame: int) -> tuple[int, int]:
        alpha = channels_by_name(out / f"beauty.{frame:04d}.exr", ("A",))[..., 0]
        rows, cols = np.nonzero(alpha > 0)
        return rows.min(), cols.max()

    (top0, right0), (top1, right1) = box(0), box(1)
    pixels_per_unit = 32 / (2 * 6 * 12 / 50)  # the camera's view at the arm's distance
    assert top0 - top1 == pytest.approx(0.8 * pixels_per_unit, abs=1.5)
    assert right0 - right1 == pytest.approx(1.0 * pixels_per_unit, abs=1.5)
