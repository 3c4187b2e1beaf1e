"""UsdSkel: the skinned meshes of a stage, posed by their skeleton's animation at a time.

UsdSkel's queries (``UsdSkel.Cache``, skeleton, skinning, animation and blend shape queries)
say what moves what; the deformation itself is numpy (scene/skinning.py). What cannot change
from frame to frame (influences, the geom bind transform, blend shape offsets, and the
bind-pose mesh as read) is kept per mesh for the whole frame range: a frame asks USD only
for the skeleton's skinning transforms and the blend shape weights at its time.

Skinned points come out in the skeleton's space, so a skinned mesh is placed by the
skeleton's local-to-world transform: its own transform does not count (as in UsdSkel's
``ComputeSkinnedPoints`` and ``BakeSkinning``)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel, Vt

from usdrender import log
from usdrender.scene import skinning
from usdrender.scene.time_varying import own_attributes_vary

_DUAL_QUATERNION = "dualQuaternion"


@dataclass
class _Shapes:
    """A mesh's blend shapes: each sub-shape's offsets (a shape's inbetweens and itself) and
    each shape's point indices (empty: every point)."""

    query: UsdSkel.BlendShapeQuery
    mapper: UsdSkel.AnimMapper | None  # animation's blend shape order to the mesh's
    offsets: list[np.ndarray]
    indices: list[np.ndarray]
    count: int  # blend shapes on the mesh


@dataclass
class SkinTarget:
    """What skins one mesh, read once: influences (N, K) in the mesh's joint order, that
    order's index in the skeleton's (-1: not a joint of it), the geom bind transform."""

    path: str
    method: str
    n_points: int
    joints: np.ndarray | None  # None: blend shapes only
    weights: np.ndarray | None
    joint_map: np.ndarray | None  # None: the skeleton's own order
    geom_bind: np.ndarray
    shapes: _Shapes | None
    static: bool  # nothing on the mesh varies: its bind-pose mesh is kept too
    # scene/meshes.py's reads of the bind-pose mesh where static, by what the extraction asked
    raw: dict = field(default_factory=dict)


@dataclass
class Pose:
    """One skinned mesh at one time: its joints' skinning transforms (in the mesh's joint
    order), the skeleton's local-to-world (None: blend shapes only, the mesh's own transform
    places it) and the weighted sub-shapes."""

    target: SkinTarget
    xforms: np.ndarray | None
    world: np.ndarray | None
    sub_weights: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def points(self, bind_points: np.ndarray) -> np.ndarray | None:
        """The posed points (None, with a warning, when the mesh has other points than its
        influences were authored for)."""
        t = self.target
        if len(bind_points) != t.n_points:
            log.warn(f"{t.path}: {len(bind_points)} points, but skinning data for {t.n_points}; "
                     "drawn in its bind pose", True)
            return None
        points = bind_points.astype(np.float64)
        if self.sub_weights is not None and t.shapes is not None:
            points = skinning.apply_blend_shapes(points, t.shapes.offsets, t.shapes.indices,
                                                 *self.sub_weights)
        if t.joints is None:
            return points
        skin = skinning.dqs_points if t.method == _DUAL_QUATERNION else skinning.lbs_points
        return skin(points, t.geom_bind, self.xforms, t.joints, t.weights)

    def normals(self, normals: np.ndarray, point_of: np.ndarray | None = None) -> np.ndarray:
        """Normals turned with their points; ``point_of``: the point of each normal, for
        face-varying ones (None: one normal per point)."""
        t = self.target
        if t.joints is None:
            return normals
        joints, weights = (t.joints, t.weights) if point_of is None else \
            (t.joints[point_of], t.weights[point_of])
        skin = skinning.dqs_normals if t.method == _DUAL_QUATERNION else skinning.lbs_normals
        return skin(normals.astype(np.float64), t.geom_bind, self.xforms, joints, weights)


@dataclass
class SkelSummary:
    """What ``usdrender info`` says of a stage's skeletons."""

    skeletons: list[str] = field(default_factory=list)
    animations: list[str] = field(default_factory=list)
    skinned_meshes: list[str] = field(default_factory=list)
    methods: dict[str, int] = field(default_factory=dict)
    blend_shapes: int = 0


def _array(value, dtype) -> np.ndarray:
    return np.asarray(value, dtype=dtype)


class Skeletons:
    """The stage's skeleton bindings and their meshes' skinning data, kept across the frames of
    a range (a new composition gets a new one: scene/mesh_cache.py)."""

    def __init__(self) -> None:
        self._cache = UsdSkel.Cache()
        self._bindings: dict[str, list[tuple[UsdSkel.SkeletonQuery, list]]] = {}
        self._targets: dict[str, SkinTarget | None] = {}

    def _root_bindings(self, root: Usd.Prim) -> list:
        path = str(root.GetPath())
        if path not in self._bindings:
            skel_root = UsdSkel.Root(root)
            self._cache.Populate(skel_root, Usd.PrimDefaultPredicate)
            found = []
            for binding in self._cache.ComputeSkelBindings(skel_root, Usd.PrimDefaultPredicate):
                query = self._cache.GetSkelQuery(binding.GetSkeleton())
                if not query:
                    log.warn(f"{binding.GetSkeleton().GetPath()}: skeleton is not valid; its "
                             "meshes are drawn in their bind pose", True)
                    continue
                found.append((query, list(binding.GetSkinningTargets())))
            self._bindings[path] = found
        return self._bindings[path]

    def pose(self, roots: list[Usd.Prim], time: Usd.TimeCode,
             xforms: UsdGeom.XformCache) -> dict[str, Pose]:
        """Every skinned mesh under ``roots`` (SkelRoot prims) posed at ``time``, by path."""
        posed: dict[str, Pose] = {}
        for root in roots:
            for query, targets in self._root_bindings(root):
                skel_xforms = None
                anim = query.GetAnimQuery()
                anim_weights = None
                for skinning_query in targets:
                    target = self._target(skinning_query, query, time)
                    if target is None:
                        continue
                    xf = world = None
                    if target.joints is not None:
                        if skel_xforms is None:
                            skel_xforms = self._skinning_transforms(query, time)
                            if skel_xforms is None:
                                break
                        xf = skel_xforms if target.joint_map is None else np.where(
                            (target.joint_map >= 0)[:, None, None],
                            skel_xforms[np.maximum(target.joint_map, 0)], np.eye(4))
                        world = np.array(xforms.GetLocalToWorldTransform(query.GetPrim()),
                                         dtype=np.float64)
                    sub = None
                    if target.shapes is not None and anim:
                        if anim_weights is None:
                            anim_weights = anim.ComputeBlendShapeWeights(time)
                        sub = self._sub_weights(target.shapes, anim_weights)
                    posed[target.path] = Pose(target, xf, world, sub)
        return posed

    @staticmethod
    def _skinning_transforms(query: UsdSkel.SkeletonQuery, time: Usd.TimeCode) -> np.ndarray | None:
        xforms = query.ComputeSkinningTransforms(time)
        if xforms is None or len(xforms) != len(query.GetJointOrder()):
            log.warn(f"{query.GetPrim().GetPath()}: skinning transforms cannot be computed "
                     "(bind or rest transforms missing); its meshes are drawn in their bind pose",
                     True)
            return None
        return np.asarray(xforms, dtype=np.float64).reshape(-1, 4, 4)

    @staticmethod
    def _sub_weights(shapes: _Shapes, anim_weights) -> tuple | None:
        if anim_weights is None or not len(anim_weights):
            return None
        weights = anim_weights
        if shapes.mapper is not None and not shapes.mapper.IsIdentity():
            weights = shapes.mapper.Remap(Vt.FloatArray(anim_weights))
        if weights is None or len(weights) != shapes.count:
            return None
        found = shapes.query.ComputeSubShapeWeights(Vt.FloatArray(weights))
        if not found:
            return None
        sub_weights, shape_of, sub_shape = found
        return (_array(sub_weights, np.float64), _array(shape_of, np.int64),
                _array(sub_shape, np.int64))

    def _target(self, q: UsdSkel.SkinningQuery, skel: UsdSkel.SkeletonQuery,
                time: Usd.TimeCode) -> SkinTarget | None:
        prim = q.GetPrim()
        path = str(prim.GetPath())
        kept = self._targets.get(path)
        if kept is not None and kept.static:
            return kept
        if path in self._targets and kept is None:
            return None  # unusable, said once
        target = self._read_target(q, skel, prim, path, time)
        self._targets[path] = target
        return target

    @staticmethod
    def _read_target(q, skel, prim: Usd.Prim, path: str, time: Usd.TimeCode) -> SkinTarget | None:
        if not prim.IsA(UsdGeom.Mesh):
            return None  # other skinnable prims (points, curves) are drawn as authored
        points = UsdGeom.Mesh(prim).GetPointsAttr().Get(time)
        n_points = 0 if points is None else len(points)
        joints = weights = joint_map = None
        if q.HasJointInfluences():
            influences = q.ComputeVaryingJointInfluences(n_points, time)
            if not influences:
                log.warn(f"{path}: joint influences do not fit its {n_points} points; drawn in "
                         "its bind pose", True)
                return None
            k = q.GetNumInfluencesPerComponent()
            joints = _array(influences[0], np.int64).reshape(-1, k)
            weights = _array(influences[1], np.float64).reshape(-1, k)
            skel_order = [str(j) for j in skel.GetJointOrder()]
            own = q.GetJointOrder()
            if own is not None:
                index = {name: i for i, name in enumerate(skel_order)}
                joint_map = np.array([index.get(str(j), -1) for j in own], dtype=np.int64)
            n_joints = len(skel_order) if own is None else len(own)
            if joints.size and (joints.min() < 0 or joints.max() >= n_joints):
                log.warn(f"{path}: joint indices outside its {n_joints} joints; drawn in its "
                         "bind pose", True)
                return None
        shapes = None
        if q.HasBlendShapes():
            query = UsdSkel.BlendShapeQuery(UsdSkel.BindingAPI(prim))
            if query.GetNumBlendShapes():
                shapes = _Shapes(query, q.GetBlendShapeMapper(),
                                 [_array(o, np.float64).reshape(-1, 3)
                                  for o in query.ComputeSubShapePointOffsets()],
                                 [_array(i, np.int64) for i in query.ComputeBlendShapePointIndices()],
                                 query.GetNumBlendShapes())
        if joints is None and shapes is None:
            return None
        return SkinTarget(path, str(q.GetSkinningMethod()), n_points, joints, weights, joint_map,
                          np.array(q.GetGeomBindTransform(time), dtype=np.float64), shapes,
                          not own_attributes_vary(prim))

    def summary(self, roots: list[Usd.Prim]) -> SkelSummary:
        out = SkelSummary()
        for root in roots:
            for query, targets in self._root_bindings(root):
                out.skeletons.append(str(query.GetPrim().GetPath()))
                anim = query.GetAnimQuery()
                if anim and str(anim.GetPrim().GetPath()) not in out.animations:
                    out.animations.append(str(anim.GetPrim().GetPath()))
                for q in targets:
                    target = self._targets.get(str(q.GetPrim().GetPath()))
                    if target is None:
                        continue
                    out.skinned_meshes.append(target.path)
                    out.methods[target.method] = out.methods.get(target.method, 0) + 1
                    out.blend_shapes += target.shapes.count if target.shapes else 0
        return out
