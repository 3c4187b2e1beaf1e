"""Build a Scene from a USD stage at one time code.

The walk keeps a *frame*: the instance transforms (N, 4, 4) that take the current root's space
to the world, so scenegraph instances and PointInstancers (nested too) become one mesh with N
instance transforms instead of N copies of the mesh."""

from __future__ import annotations

import gc
import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import NamedTuple

import numpy as np
from pxr import Sdf, Tf, Usd, UsdGeom, UsdLux, UsdSkel

from usdrender import log
from usdrender.errors import InputError, listing
from usdrender.scene import subdivision
from usdrender.scene.camera import MAX_CLIP_PLANES, extract_camera, framing_camera
from usdrender.scene.curves import extract_curves
from usdrender.scene.dome import extract_dome, is_dome
from usdrender.scene.identity import NOT_INSTANCED, AssetLookup, InstanceLabels, instance_names, proxy_path
from usdrender.scene.implicit import IMPLICIT_TYPES, extract_implicit, primvar_color
from usdrender.scene.inherited import InheritedPrimvars, own_primvar
from usdrender.scene.layer_files import check_layer_files
from usdrender.scene.lights import LightAssets, drop_invalid, extract_light, headlight
from usdrender.scene.materials import DEFAULT_MATERIAL_PURPOSE, MaterialTable
from usdrender.scene.materialx.files import attach_materialx
from usdrender.scene.mesh_cache import StaticMeshCache
from usdrender.scene.meshes import MeshArrays, gil_handed_over, start_meshes
from usdrender.scene.points import PointSet, extract_points
from usdrender.scene.skel import Skeletons
from usdrender.scene.texture_files import TextureFiles, not_regular
from usdrender.scene.types import PRIMVAR_A, PRIMVAR_RGB, Group, LightSet, Mesh, PrimvarSource, Scene
from usdrender.scene.usd_errors import composition_error_text, not_utf8, tf_error_text
from usdrender.scene.validate import check_camera, checked_instances, finite_instances, singular_rows

DEFAULT_PURPOSES = ("default", "render")
IDENTITY = np.eye(4)
# Drawn geometry stays this close to the origin: the GPU's squared distances (float32, up to
# 3.4e38) overflow past about 1.8e19, and bounds, shadow maps and culling take differences.
MAX_COORDINATE = 1e18
INHERIT_STEP = 200  # levels InheritedPrimvars may recurse through at once
MAX_NESTING = 100  # instances and PointInstancers inside each other's prototypes
MAX_INSTANCES = 1 << 24  # instance transforms in a scene: about 300 bytes each on the way


def open_stage(path: str, load_payloads: bool = True,
               variants: list[tuple[str, str, str]] | None = None) -> Usd.Stage:
    """Open a .usda/.usdc/.usd/.usdz; ``variants`` are (prim path, set, value) selections."""
    if not os.path.exists(path):
        raise InputError(f"{path}: no such stage file")
    if not os.access(path, os.R_OK) or os.path.isdir(path):
        raise InputError(f"{path}: stage file is not readable")
    problem = not_regular(path)
    if problem:  # USD would wait on a FIFO for ever
        raise InputError(f"{path}: stage file is {problem}")
    load = Usd.Stage.LoadAll if load_payloads else Usd.Stage.LoadNone
    layers = check_layer_files(path, load_payloads)  # held open: the stage reuses them
    try:
        stage = Usd.Stage.Open(path, load)
    except Tf.ErrorException as exc:
        raise InputError(f"{path}: cannot open stage ({tf_error_text(exc, path)})") from None
    del layers
    if stage is None:
        where = not_utf8(path)
        raise InputError(f"{path}: cannot open stage" + (f" (not UTF-8 text at {where})" if where else ""))
    select_variants(stage, variants or [])
    # MaterialX documents: read with the materialx package (usd-core cannot compose them)
    documents = attach_materialx(stage)
    for err in stage.GetCompositionErrors():
        text = composition_error_text(err)
        if any(doc in text for doc in documents):
            continue  # a .mtlx reference, handled above
        log.warn(f"composition: {text}", True)
    return stage


def select_variants(stage: Usd.Stage, variants: list[tuple[str, str, str]]) -> None:
    """(prim path, set, value) selections, each checked: exit 2 naming the one that is wrong."""
    for prim_path, vset, value in variants:
        prim = stage.GetPrimAtPath(prim_path)
        if not prim:
            with_sets = [str(p.GetPath()) for p in stage.Traverse() if p.GetVariantSets().GetNames()]
            raise InputError(f"--variant {prim_path}:{vset}={value}: no prim at {prim_path} "
                             f"(variant sets are on {listing(with_sets, 'prim')})")
        sets = prim.GetVariantSets()
        if vset not in sets.GetNames():
            raise InputError(f"--variant {prim_path}:{vset}={value}: {prim_path} has no variant set "
                             f"{vset!r} (sets: {', '.join(sets.GetNames()) or 'none'})")
        names = sets.GetVariantSet(vset).GetVariantNames()
        if value not in names:
            raise InputError(f"--variant {prim_path}:{vset}={value}: no variant {value!r} "
                             f"(variants: {', '.join(names)})")
        sets.GetVariantSet(vset).SetVariantSelection(value)


def resolve_time(stage: Usd.Stage, time: float | None) -> Usd.TimeCode:
    if time is not None:
        return Usd.TimeCode(time)
    if stage.HasAuthoredTimeCodeRange():
        return Usd.TimeCode(stage.GetStartTimeCode())
    return Usd.TimeCode.Default()


def find_camera(stage: Usd.Stage, wanted: str) -> Usd.Prim:
    if wanted.startswith("/"):
        prim = stage.GetPrimAtPath(wanted)
        if not prim or not prim.IsA(UsdGeom.Camera):
            raise InputError(f"--camera {wanted}: no UsdGeomCamera at that path")
        return prim
    matches = [p for p in stage.Traverse() if p.IsA(UsdGeom.Camera) and p.GetName() == wanted]
    if not matches:
        raise InputError(f"--camera {wanted}: no camera of that name in the stage")
    return matches[0]


# Gprims drawn as triangles: meshes, the implicit shapes, points (spheres), basis curves
_DRAWN_TYPES = (UsdGeom.Mesh, *IMPLICIT_TYPES, UsdGeom.Points, UsdGeom.BasisCurves)


class _Found(NamedTuple):
    """A gprim met in the walk (_Walker.add_mesh)."""

    prim: Usd.Prim
    binding: Usd.Prim  # the prim whose bindings apply: its instance proxy through instances
    path: Sdf.Path
    text: str  # path.pathString: dicts keyed by it hash without a USD call
    type_name: str
    instances: np.ndarray
    rows: np.ndarray
    labels: np.ndarray


class _Kind(NamedTuple):
    """What a prim's type makes of it in the walk (_Walker.kind)."""

    imageable: bool
    instancer: bool
    drawn: bool
    camera: bool
    skel_root: bool
    gprim: bool
    subset: bool


_KIND_SCHEMAS = ((UsdGeom.Imageable,), (UsdGeom.PointInstancer,), _DRAWN_TYPES, (UsdGeom.Camera,),
                 (UsdSkel.Root,), (UsdGeom.Gprim,), (UsdGeom.Subset,))


def combine_per_instance(points: PointSet, per_row: np.ndarray | None, mask: int, rows: int):
    """Per-instance primvars of a point set drawn ``rows`` times: instance k * rows + r is point
    k in row r; a point's own per-point value wins over what its row inherits."""
    if not (mask or points.mask):
        return None, 0
    k = len(points.transforms)
    base = np.tile(points.arrays.colors[0], (k * rows, 1))
    if mask:
        rows_part = np.tile(per_row, (k, 1))
        for bit, channels in ((PRIMVAR_RGB, slice(0, 3)), (PRIMVAR_A, slice(3, 4))):
            if mask & bit:
                base[:, channels] = rows_part[:, channels]
    if points.mask:
        own = np.repeat(points.primvars, rows, axis=0)
        for bit, channels in ((PRIMVAR_RGB, slice(0, 3)), (PRIMVAR_A, slice(3, 4))):
            if points.mask & bit:
                base[:, channels] = own[:, channels]
    return base, mask | points.mask


def _instance_boxes(meshes: list[Mesh]) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) world-space min and max of every instance's transformed box, instances of all
    meshes in order (extents are not trusted), in a few batched calls: scenes hold thousands
    of meshes."""
    box = np.empty((len(meshes), 2, 3))  # (M, 2, 3): each mesh's local min and max
    found = [i for i, m in enumerate(meshes) if m.local_bounds is not None]
    if found:  # by the triangulation's workers
        box[found] = np.stack([meshes[i].local_bounds for i in found])
    if len(found) < len(meshes):
        missing = [i for i, m in enumerate(meshes) if m.local_bounds is None]
        sizes = np.array([len(meshes[i].positions) for i in missing])
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        points = np.concatenate([meshes[i].positions for i in missing])
        box[missing, 0] = np.minimum.reduceat(points, starts)
        box[missing, 1] = np.maximum.reduceat(points, starts)
    lo_local, hi_local = box[:, 0], box[:, 1]
    counts = np.array([m.instances.shape[0] for m in meshes])
    instances = np.concatenate([m.instances for m in meshes])  # (N, 4, 4)
    lo = np.repeat(lo_local, counts, axis=0)
    hi = np.repeat(hi_local, counts, axis=0)
    # a corner's world coordinate is the sum of one term per local axis (x m0 + y m1 + z m2 +
    # m3): the box's min and max take each term's min and max, with no corner made. Summed in
    # that order, as a corner is, and rounding being monotonic, the result is the corners' own
    # min and max to the bit (a PointInstancer's 100,000 instances took 8 corners each before)
    world_lo = world_hi = None
    for axis in range(3):
        row = instances[:, axis, :3]
        low, high = lo[:, axis:axis + 1] * row, hi[:, axis:axis + 1] * row
        low, high = np.minimum(low, high), np.maximum(low, high)
        if world_lo is None:
            world_lo, world_hi = low, high
        else:
            world_lo += low
            world_hi += high
    world_lo += instances[:, 3, :3]
    world_hi += instances[:, 3, :3]
    # the local box too: a huge mesh scaled down still overflows where its points are used
    local = np.repeat(np.maximum(np.abs(lo_local), np.abs(hi_local)).max(axis=1), counts)
    far = np.where(local > MAX_COORDINATE, np.inf, 0.0)[:, None]
    return world_lo - far, world_hi + far


def _joined(parts: list[np.ndarray]) -> np.ndarray:
    """np.concatenate, without a copy of the one part most meshes have."""
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


def _is_identity(matrix: np.ndarray) -> bool:
    return bool(np.array_equal(matrix, IDENTITY))


def _compose(relative: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """``relative`` (4, 4) then each of ``frame``'s (N, 4, 4) transforms; the frame itself where
    ``relative`` is the identity (a prototype's untransformed prims: a PointInstancer's 100,000
    rows were multiplied by it), which only a signed zero or a non-finite row (dropped either
    way) could tell apart."""
    return frame if _is_identity(relative) else np.matmul(relative, frame)


def _near_enough(meshes: list[Mesh]) -> tuple[list[Mesh], tuple[np.ndarray, np.ndarray]]:
    """The meshes without their instances that reach beyond MAX_COORDINATE (warned about, bad
    input), and the world bounds of the rest; a frame whose every prim is scaled to 0 has
    none: a point at the origin."""
    if not meshes:
        return meshes, (np.zeros(3), np.zeros(3))
    lo, hi = _instance_boxes(meshes)
    near = (np.abs(lo) <= MAX_COORDINATE).all(axis=1) & (np.abs(hi) <= MAX_COORDINATE).all(axis=1)
    if not near.all():
        kept = []
        ends = np.cumsum([m.instances.shape[0] for m in meshes])
        for mesh, end in zip(meshes, ends, strict=True):
            rows = near[end - mesh.instances.shape[0]:end]
            if rows.all():
                kept.append(mesh)
                continue
            where = "it reaches" if not rows.any() else "instances that reach"
            log.warn(f"{mesh.path}: {where} farther than 1e18 from the origin (squared distances "
                     "overflow the GPU's floats there); not drawn", True)
            if rows.any():
                mesh.instances = mesh.instances[rows]
                if mesh.instance_primvars is not None:
                    mesh.instance_primvars = mesh.instance_primvars[rows]
                kept.append(mesh)
        meshes, lo, hi = kept, lo[near], hi[near]
        if not meshes:
            return meshes, (np.zeros(3), np.zeros(3))
    return meshes, (lo.min(axis=0), hi.max(axis=0))


class _Walker:
    def __init__(self, stage: Usd.Stage, time: Usd.TimeCode, purposes: tuple[str, ...],
                 texture_files: TextureFiles | None, material_purpose: str = DEFAULT_MATERIAL_PURPOSE,
                 mesh_cache: StaticMeshCache | None = None, refine_level: int = 0,
                 velocity_base: Usd.TimeCode | None = None):
        self.time = time
        # PointInstancers' samples (protoIndices, positions, velocities) are read here and moved
        # by their velocities to ``time``: the frame's, for the scene at a shutter time
        self.instance_time = time if velocity_base is None else velocity_base
        self.velocity_base = velocity_base  # meshes and points with velocities move from it too
        self.mesh_cache = mesh_cache
        self.refine_level = refine_level
        self.purposes = set(purposes) | {"default"}
        self.xforms = UsdGeom.XformCache(time)
        self.materials = MaterialTable(time, texture_files, material_purpose)
        self.light_assets = LightAssets(self.materials.files)  # IES profiles, RectLight textures
        self.meshes: dict[tuple, Mesh] = {}
        # gprims met in the walk (_Found: the prim, the prim whose bindings apply, its path,
        # type, instance transforms, the chain of each instance and each instance's label,
        # scene/identity.py); their materials are resolved together in finish()
        self.found: list[_Found] = []
        self.pending: dict[tuple, tuple[Usd.Prim, int | None, list[np.ndarray], list[np.ndarray],
                                        list[np.ndarray]]] = {}
        self.labels = InstanceLabels()
        self.assets = AssetLookup(stage)
        self.subsets: dict[tuple, list] = {}
        self.paths: dict[tuple, Sdf.Path] = {}  # pending key -> its prim's path
        self.type_names: dict[tuple, str] = {}  # pending key -> its prim's type name
        # instance chains: per instance transform, the (prototype, instance) pairs entered to
        # reach it, outermost first, so each instance's inherited primvars can be found
        self.chains: list[tuple] = [()]
        self._chain_ids: dict[tuple, int] = {(): 0}
        self.inherited = InheritedPrimvars(time)
        self.lights = []
        self.cameras: list[Usd.Prim] = []
        self.skipped: dict[str, int] = {}
        self.subdivided: list[str] = []
        self.instanced_lights = 0
        self.hidden = 0  # meshes not drawn because every instance is scaled to 0
        self.expanding: set = set()  # PointInstancers whose prototypes are being walked
        self.instance_total = 0  # instance transforms made so far (count_instances)
        self.domes = []
        self.authored_names: dict = {}  # gprim path (pathString) -> its authored property names
        self.skel_roots: list[Usd.Prim] = []  # SkelRoots outside instances (scene/skel.py)
        self.skel_in_instances = 0
        self.skeletons = mesh_cache.skeletons if mesh_cache is not None else Skeletons()
        self._types: dict[tuple, bool] = {}  # (prim type name, schema) -> IsA (see is_a)
        self._kinds: dict[str, _Kind] = {}  # prim type name -> what the walk does with it
        # prims with a GeomSubset child met in the walk: only they can have materialBind subsets
        self.subset_parents: set = set()

    def is_a(self, prim: Usd.Prim, schema, type_name: str | None = None) -> bool:
        """``prim.IsA(schema)``, asked of USD once per prim type name: a typed schema's IsA
        follows from the type name (and, for a type this USD lacks, the stage's fallback
        types: one stage a walk), and USD's call costs several times the look-up, several
        times a prim. ``type_name``: the prim's, where the caller has it."""
        key = (prim.GetTypeName() if type_name is None else type_name, schema)
        found = self._types.get(key)
        if found is None:
            found = self._types[key] = bool(prim.IsA(schema))
        return found

    def kind(self, prim: Usd.Prim, type_name: str) -> _Kind:
        """The walk's questions about a prim's type, answered once per type name."""
        found = self._kinds.get(type_name)
        if found is None:
            found = self._kinds[type_name] = _Kind(*(
                any(self.is_a(prim, t, type_name) for t in schemas) for schemas in _KIND_SCHEMAS))
        return found

    def world(self, prim: Usd.Prim) -> np.ndarray:
        return np.array(self.xforms.GetLocalToWorldTransform(prim), dtype=np.float64)

    def chain_id(self, chain: tuple) -> int:
        found = self._chain_ids.get(chain)
        if found is None:
            found = self._chain_ids[chain] = len(self.chains)
            self.chains.append(chain)
        return found

    def relative(self, prim: Usd.Prim, base: Usd.Prim | None) -> np.ndarray:
        """``prim``'s transform into ``base``'s space (None: the world), as the product of the
        local transforms between them: inverting ``base``'s world transform would fail where
        it is scaled to zero (a Scope of prototypes hidden that way)."""
        if base is None:
            return self.world(prim)
        return np.array(self.xforms.ComputeRelativeTransform(prim, base)[0], dtype=np.float64)

    def walk(self, root: Usd.Prim, frame: np.ndarray, base: Usd.Prim | None, include_root: bool,
             top_level: bool, proxies: tuple = (), rows: np.ndarray | None = None,
             defined_only: bool = True, depth: int = 0, labels: np.ndarray | None = None) -> None:
        """``frame`` takes ``base``'s space (None: the world, and inside a scenegraph prototype
        the prototype's) to the world, once per instance;
        ``proxies``: (prototype path, instance path) of the instances entered so far,
        innermost last, to find the instance proxies whose material bindings apply; ``rows``:
        the chain (self.chains) of each row of ``frame``; ``defined_only``: False for
        PointInstancer prototypes, which draw even when defined under an ``over`` (as in Storm);
        ``depth``: the instances and instancers this walk is nested in; ``labels``: each row's
        instance label (the innermost PointInstancer's, else the outermost native instance's)."""
        if depth > MAX_NESTING:  # each level is a few Python frames: stop well before the limit
            raise InputError(f"{root.GetPath()}: instances and PointInstancers nested more than "
                             f"{MAX_NESTING} deep, each inside the last one's prototype")
        self.count_instances(root, len(frame))
        rows = np.zeros(len(frame), np.int32) if rows is None else rows
        labels = np.full(len(frame), NOT_INSTANCED, np.int64) if labels is None else labels
        predicate = Usd.PrimDefaultPredicate if defined_only else \
            Usd.PrimIsActive & Usd.PrimIsLoaded & ~Usd.PrimIsAbstract
        it = iter(Usd.PrimRange(root, predicate))
        if not include_root:
            next(it)
        instance_prims: list[Usd.Prim] = []
        for prim in it:
            type_name = prim.GetTypeName()
            kind = self.kind(prim, type_name)  # one type name a prim, its answers kept
            if kind.subset:
                self.subset_parents.add(prim.GetPath().GetParentPath().pathString)
            if kind.imageable:
                names = prim.GetAuthoredPropertyNames()
                # unauthored visibility is inherited and an unauthored purpose is the parent's,
                # both of which were kept: only authored ones can exclude a subtree
                # (ComputePurpose walks the ancestors, so ask it then)
                if ("visibility" in names and prim.GetAttribute("visibility").Get(self.time)
                        == UsdGeom.Tokens.invisible) or (
                        "purpose" in names and prim.GetAttribute("purpose").HasAuthoredValue() and
                        str(UsdGeom.Imageable(prim).ComputePurpose()) not in self.purposes):
                    it.PruneChildren()
                    continue
            if prim.IsInstance():
                instance_prims.append(prim)
                it.PruneChildren()
            elif kind.instancer:
                rel = self.relative(prim, base)
                self.instancer(prim, _compose(rel, frame), proxies, rows, depth, labels)
                it.PruneChildren()
            elif kind.drawn:
                path = prim.GetPath()
                text = path.pathString
                self.authored_names[text] = names  # read again by the extraction
                # at the top level the frame and root are identities: the world matrix itself
                instances = self.world(prim)[None] if top_level else \
                    _compose(self.relative(prim, base), frame)
                self.add_mesh(prim, instances, proxies, rows, labels, path, type_name, text)
            elif prim.HasAPI(UsdLux.LightAPI):
                if top_level and is_dome(prim):
                    dome = extract_dome(prim, self.time, self.world(prim), self.materials.files)
                    if dome is not None:
                        self.domes.append(dome)
                elif top_level:
                    light = extract_light(prim, self.time, self.xforms, self.light_assets)
                    if light is not None:
                        self.lights.append(light)
                else:
                    self.instanced_lights += 1
            elif kind.camera:
                if top_level:
                    self.cameras.append(prim)
            elif kind.skel_root:  # walked on: its meshes are drawn, posed in finish()
                if top_level:
                    self.skel_roots.append(prim)
                else:
                    self.skel_in_instances += 1
            elif kind.gprim:
                name = str(type_name)
                self.skipped[name] = self.skipped.get(name, 0) + 1
        # instances of one prototype (and one inherited material) are walked once, together
        groups: dict[tuple, tuple[Usd.Prim, Usd.Prim, list[np.ndarray], list[np.ndarray],
                                  list[np.ndarray]]] = {}
        bound = self.materials.indices_for(instance_prims)
        outer, outer_rows = np.unique(rows, return_inverse=True)
        for prim, index in zip(instance_prims, bound, strict=True):
            proto = prim.GetPrototype()
            rel = self.relative(prim, base)
            group = groups.setdefault((str(proto.GetPath()), index), (proto, prim, [], [], []))
            group[2].append(_compose(rel, frame))
            own = self.labels.add(str(prim.GetPath()), 1, False, proxy_path(str(prim.GetPath()), proxies)) \
                if (labels < 0).any() else 0
            group[4].append(np.where(labels < 0, own, labels))
            step = ((proto.GetPath(), prim.GetPath()),)
            ids = np.array([self.chain_id(self.chains[c] + step) for c in outer], np.int32)
            group[3].append(ids[outer_rows.reshape(-1)])
        for proto, first, frames, chains, inner in groups.values():
            # the first instance stands for the group when bindings are read through proxies
            self.walk(proto, np.concatenate(frames), None, False, False,
                      proxies + ((proto.GetPath(), first.GetPath()),), np.concatenate(chains),
                      depth=depth + 1, labels=np.concatenate(inner))

    def count_instances(self, prim: Usd.Prim, count: int) -> None:
        """Stop before instance transforms exhaust memory: nested PointInstancers multiply
        (three levels of 1,000 points make 10^9), and a small file can nest many."""
        self.instance_total += count
        if count > MAX_INSTANCES or self.instance_total > MAX_INSTANCES:
            raise InputError(f"{prim.GetPath()}: the stage's instances would number more than "
                             f"{MAX_INSTANCES:,} (each nested PointInstancer or instance multiplies "
                             "those it holds)")

    def instancer(self, prim: Usd.Prim, frame: np.ndarray, proxies: tuple = (),
                  rows: np.ndarray | None = None, depth: int = 0,
                  labels: np.ndarray | None = None) -> None:
        path = prim.GetPath()
        if path in self.expanding:
            log.warn(f"{path}: a prototype of this PointInstancer holds the instancer itself (a "
                     "cycle); its instances inside that prototype are skipped", True)
            return
        self.expanding.add(path)
        try:
            self._instancer(prim, frame, proxies, rows, depth)
        finally:
            self.expanding.discard(path)

    def _instancer(self, prim: Usd.Prim, frame: np.ndarray, proxies: tuple,
                   rows: np.ndarray | None, depth: int) -> None:
        rows = np.zeros(len(frame), np.int32) if rows is None else rows
        pi = UsdGeom.PointInstancer(prim)
        path = prim.GetPath()
        proto_paths = pi.GetPrototypesRel().GetTargets()
        indices = pi.GetProtoIndicesAttr().Get(self.instance_time)
        if indices is None or not proto_paths:
            return
        indices = np.asarray(indices, dtype=np.int64)
        # at a frame the base time is the time: USD moves the positions and orientations of
        # the sample before it by their velocities and angularVelocities (as at a shutter time)
        xforms = pi.ComputeInstanceTransformsAtTime(self.time, self.instance_time,
                                                    UsdGeom.PointInstancer.ExcludeProtoXform,
                                                    UsdGeom.PointInstancer.IgnoreMask)
        inner = np.asarray(xforms, dtype=np.float64).reshape(-1, 4, 4)
        if inner.shape[0] != indices.size:
            log.warn(f"{path}: PointInstancer transforms do not match protoIndices; skipped", True)
            return
        keep = np.ones(indices.size, dtype=bool)
        mask = pi.ComputeMaskAtTime(self.instance_time)
        if mask is not None and len(mask):
            keep &= np.asarray(mask, dtype=bool)
        bad = (indices < 0) | (indices >= len(proto_paths))
        if bad.any():
            log.warn(f"{path}: {int(bad.sum())} protoIndices out of range; those instances skipped",
                     True)
            keep &= ~bad
        singular = keep & singular_rows(inner)
        if singular.any():  # hidden by a scale of 0 (an animator's way): not drawn, said once
            log.warn(f"{path}: instances whose scales or orientations make their transform "
                     "singular (scaled to 0 on some axis) are not drawn", True)
            keep &= ~singular
        stage = prim.GetStage()
        # instance k: label base + k
        base = self.labels.add(str(path), indices.size, True, proxy_path(str(path), proxies))
        for p, proto_path in enumerate(proto_paths):
            sel = keep & (indices == p)
            if not sel.any():
                continue
            proto = stage.GetPrimAtPath(proto_path)
            if not proto:
                log.warn(f"{path}: prototype {proto_path} does not exist", True)
                continue
            # row k * len(frame) + r: prototype instance k inside outer row r
            self.count_instances(prim, int(sel.sum()) * len(frame))
            combined = inner[sel] if len(frame) == 1 and _is_identity(frame[0]) else \
                np.matmul(inner[sel][:, None], frame[None]).reshape(-1, 4, 4)
            # a prototype's ancestors do not move it (ExcludeProtoXform keeps only its own)
            self.walk(proto, combined, proto.GetParent(), True, False, proxies,
                      np.tile(rows, int(sel.sum())), defined_only=False, depth=depth + 1,
                      labels=np.repeat(base + np.flatnonzero(sel), len(frame)))

    def add_mesh(self, prim: Usd.Prim, instances: np.ndarray, proxies: tuple = (),
                 rows: np.ndarray | None = None, labels: np.ndarray | None = None,
                 path: Sdf.Path | None = None, type_name: str | None = None,
                 text: str | None = None) -> None:
        """``path``, ``type_name``, ``text`` (the path's pathString): the prim's, where the
        caller has them."""
        binding_prim = self.proxy_prim(prim, proxies)
        rows = np.zeros(len(instances), np.int32) if rows is None else rows
        labels = np.full(len(instances), NOT_INSTANCED, np.int64) if labels is None else labels
        path = prim.GetPath() if path is None else path
        self.found.append(_Found(prim, binding_prim, path, path.pathString if text is None else text,
                                 prim.GetTypeName() if type_name is None else type_name,
                                 instances, rows, labels))

    @staticmethod
    def proxy_prim(prim: Usd.Prim, chain: tuple) -> Usd.Prim:
        """The instance proxy of a prototype prim through a chain of instances (bindings and
        inherited primvars on an instance root reach the prototype's prims through it)."""
        if not chain:
            return prim
        path = prim.GetPath()
        for proto_path, instance_path in reversed(chain):
            path = path.ReplacePrefix(proto_path, instance_path)
        proxy = prim.GetStage().GetPrimAtPath(path)
        return proxy if proxy else prim

    def bind_found(self) -> None:
        """Materials of every gprim and GeomSubset met in the walk, in one batched UsdShade call;
        then one pending mesh per prototype prim, material and subset materials."""
        subsets = [self.geom_subsets(f.binding, f.text, f.type_name) for f in self.found]
        flat = [s.GetPrim() for found in subsets for s in found]
        indices = self.materials.indices_for([f.binding for f in self.found] + flat)
        subset_indices = iter(indices[len(self.found):])
        for f, index, found in zip(self.found, indices[:len(self.found)], subsets, strict=True):
            prim, binding = f.prim, f.binding
            if index is None:
                own = f.path if binding is prim else None  # a proxy has its own path
                index = self.materials.unbound_index_for(
                    prim, lambda binding=binding, own=own: self.inherited_of_parent(binding, own),
                    self.authored_names.get(f.text))
            bound = [(subset, next(subset_indices)) for subset in found] if found else []
            # one mesh per prototype prim and its materials
            key = (f.text, index, tuple(i for _, i in bound))
            if key in self.pending:  # the same prototype reached again: only more instances
                self.pending[key][2].append(f.instances)
                self.pending[key][3].append(f.rows)
                self.pending[key][4].append(f.labels)
                continue
            self.pending[key] = (prim, index, [f.instances], [f.rows], [f.labels])
            self.subsets[key] = bound
            self.paths[key] = f.path
            self.type_names[key] = f.type_name
        self.found.clear()

    def inherited_of_parent(self, prim: Usd.Prim, path: Sdf.Path | None = None) -> dict:
        """InheritedPrimvars.of_parent at any depth: it recurses once per ancestor not yet
        seen, so for a deep prim (1,000 levels exceeded Python's recursion limit) the
        ancestors are asked first, every INHERIT_STEP levels from the top, each reusing the
        one above. ``path``: the prim's, where the caller has it."""
        path = prim.GetPath() if path is None else path
        if path.pathElementCount > INHERIT_STEP:
            stage = prim.GetStage()
            for prefix in path.GetPrefixes()[INHERIT_STEP:-1:INHERIT_STEP]:
                above = stage.GetPrimAtPath(prefix)
                if above:
                    self.inherited.of_parent(above)
        return self.inherited.of_parent(prim, path)

    def inherited_for(self, prim: Usd.Prim, rows: np.ndarray, source: PrimvarSource,
                      path: Sdf.Path, key_path: str):
        """The primvars of ``source`` that ``prim`` (at ``path``, ``key_path`` its pathString)
        inherits instead of authoring: those every instance inherits alike ({name: primvar},
        read like the prim's own), and per instance the ones that differ between instances
        ((N, 4) values and their PRIMVAR_* channels)."""
        same: dict = {}
        per_row = None
        mask = 0
        names = self.authored_names.get(key_path, ())
        chains = np.unique(rows) if len(rows) > 1 else rows
        sets = None
        for name, channels, bit in ((source.rgb, slice(0, 3), PRIMVAR_RGB),
                                    (source.a, slice(3, 4), PRIMVAR_A)):
            # the authored names spare a USD call for the common prim that has no such primvar
            if not name or (f"primvars:{name}" in names and own_primvar(prim, name)):
                continue
            if sets is None:
                sets = [self.inherited_of_parent(self.proxy_prim(prim, self.chains[c]),
                                                 None if self.chains[c] else path) for c in chains]
            found = [inherited.get(name) for inherited in sets]
            if all(pv is None for pv in found):
                continue
            width = channels.stop - channels.start
            values = [None if pv is None else self.inherited.value(pv, width) for pv in found]
            if len(set(values)) == 1:
                same[name] = found[0]
                continue
            fallback = source.vertex_value()[channels]
            table = np.array([fallback if v is None else v for v in values], np.float32)
            if per_row is None:
                per_row = np.tile(np.array(source.vertex_value(), np.float32), (len(rows), 1))
            per_row[:, channels] = table[np.searchsorted(chains, rows)]
            mask |= bit
        return same, per_row, mask

    def finish(self) -> None:
        """Extract every gprim met in the walk: polygon meshes together in one batch."""
        self.bind_found()
        self.materials.finish()
        subsets = self.subsets
        sources = {key: self.primvar_source(index, subsets[key])
                   for key, (_, index, *_) in self.pending.items()}
        inherited = {key: self.inherited_for(prim, _joined(rows), sources[key], self.paths[key],
                                             key[0])
                     for key, (prim, _, _, rows, _) in self.pending.items()}
        polygon = [(key, prim, index) for key, (prim, index, *_) in self.pending.items()
                   if self.is_a(prim, UsdGeom.Mesh, self.type_names[key])]
        posed = self.skeletons.pose(self.skel_roots, self.time, self.xforms) \
            if self.skel_roots else {}
        # the meshes' arrays as their chunks finish: the loop below finishes the first meshes
        # while the workers triangulate the others
        results = start_meshes(
            [(prim, sources[key], self.materials.uv_primvar_for(index))
             for key, prim, index in polygon], self.time,
            [self.authored_names.get(key[0]) for key, _, _ in polygon],
            [inherited[key][0] for key, _, _ in polygon], self.mesh_cache, self.refine_level,
            posed, self.velocity_base)
        request_of = {key: i for i, (key, _, _) in enumerate(polygon)}
        stacked = {}
        for key, (_, _, instances, _, _) in self.pending.items():
            pose = posed.get(key[0])
            # skinned points are in the skeleton's space
            stacked[key] = pose.world[None] if pose is not None and pose.world is not None \
                else _joined(instances)
        # every mesh's instances checked at once (points multiply theirs: checked on their own)
        checks, clean = checked_instances(list(stacked.values()))
        flags = dict(zip(stacked, zip(checks, clean.tolist(), strict=True), strict=True))
        for key, (prim, index, _, rows, labels) in self.pending.items():
            same, per_row, mask = inherited[key]
            instances = stacked[key]
            checked, drawable = flags[key]
            # a skinned mesh is one instance, at its skeleton
            rows = _joined(rows)[:len(instances)]
            labels = _joined(labels)[:len(instances)]
            if key in request_of:
                arrays = results.get(request_of[key])
                if arrays is not None and arrays.subdivided:
                    self.subdivided.append(key[0])
            elif self.is_a(prim, UsdGeom.Points):
                points = extract_points(prim, self.time, sources[key], same, self.velocity_base)
                if points is None:
                    continue
                arrays = points.arrays
                per_row, mask = combine_per_instance(points, per_row, mask, len(instances))
                count = len(points.transforms)  # instance k * rows + r: point k in row r
                rows, labels = np.tile(rows, count), np.tile(labels, count)
                with np.errstate(invalid="ignore", over="ignore"):  # checked whole just below
                    instances = np.matmul(points.transforms[:, None], instances[None]).reshape(-1, 4, 4)
                checked, drawable = None, False
            elif self.is_a(prim, UsdGeom.BasisCurves):
                arrays = extract_curves(prim, self.time, sources[key], same)
            else:
                arrays = extract_implicit(prim, self.time) if self.mesh_cache is None else \
                    self.mesh_cache.implicit(prim, self.time, extract_implicit)
                if arrays is not None:
                    arrays.colors[:] = primvar_color(prim, self.time, sources[key], same)
            if arrays is None:
                continue
            if not drawable:  # some instance not finite or singular: warned about, left out
                keep = finite_instances(key[0], instances, checked)
                if keep is None:
                    continue
                if not keep.any():
                    self.hidden += 1  # scaled to 0: a frame without it still renders
                    continue
                instances, rows, labels = instances[keep], rows[keep], labels[keep]
                if per_row is not None:
                    per_row = per_row[keep]
            self.make_mesh(key, prim, index, arrays, instances, subsets[key], sources[key])
            mesh = self.meshes[key]
            mesh.instance_labels = labels
            mesh.names, mesh.name_index = instance_names(key[0], self.chains, rows, self.assets, prim)
            if mask:
                self.meshes[key].instance_primvars = per_row
                self.meshes[key].instance_primvar_mask = mask

    def geom_subsets(self, prim: Usd.Prim, walked: str, type_name: str) -> list[UsdGeom.Subset]:
        """GeomSubsets of family materialBind (their bound materials override the mesh's);
        ``walked``, ``type_name``: the path (pathString) and type of the prim the walk met
        (``prim`` is its instance proxy where bindings come through one), whose children it
        saw: none a GeomSubset, there is no call to make."""
        if walked not in self.subset_parents or not self.is_a(prim, UsdGeom.Mesh, type_name) \
                or not prim.GetChildrenNames():
            return []
        return UsdGeom.Subset.GetGeomSubsets(UsdGeom.Imageable(prim), UsdGeom.Tokens.face,
                                             "materialBind")

    def primvar_source(self, index: int | None, subsets: list) -> PrimvarSource:
        """The primvars a mesh's one vertex colour carries: its material's, and for a channel
        that material reads nothing into, the first GeomSubset material's that does."""
        own = self.materials.color_source_for(index)
        if not subsets:  # the material's own (frozen: shared, not copied)
            return own
        sources = [own] + [self.materials.color_source_for(i) for _, i in subsets if i is not None]
        rgb = next((src for src in sources if src.rgb), own)
        a = next((src for src in sources if src.a), own)
        return PrimvarSource(rgb.rgb, rgb.rgb_fallback, a.a, a.a_fallback)

    def make_mesh(self, key: tuple, prim: Usd.Prim, index: int | None, arrays: MeshArrays,
                  instances: np.ndarray, subsets: list, source: PrimvarSource) -> None:
        indices, groups, tri_face = self.material_groups(arrays, 0 if index is None else index,
                                                         subsets)
        self.meshes[key] = Mesh(
            path=key[0], positions=arrays.positions, normals=arrays.normals, uvs=arrays.uvs,
            colors=arrays.colors, indices=indices, instances=instances, tri_face=tri_face,
            groups=tuple(self.primvar_group(key[0], g, source) for g in groups),
            double_sided=arrays.double_sided or self.double_sided(prim, key),
            local_bounds=arrays.bounds,
        )

    def double_sided(self, prim: Usd.Prim, key: tuple) -> bool:
        """The doubleSided of the gprim pending at ``key``; a mesh's fallback (False) without a
        USD call where the walk's authored names show it unauthored (other schemas have their
        own: a Plane's is true)."""
        names = self.authored_names.get(key[0])
        if names is not None and "doubleSided" not in names and \
                self.is_a(prim, UsdGeom.Mesh, self.type_names[key]):
            return False
        return bool(UsdGeom.Gprim(prim).GetDoubleSidedAttr().Get(self.time))

    def primvar_group(self, path: str, group: Group, source: PrimvarSource) -> Group:
        """``group`` with the channels of the vertex colour that hold what its material reads;
        the inputs of a GeomSubset material whose primvars differ get their readers' fallbacks."""
        m = self.materials.materials[group.material]
        rgb = m.primvars.rgb is None or (m.primvars.rgb, m.primvars.rgb_fallback) == \
            (source.rgb, source.rgb_fallback)
        a = m.primvars.a is None or (m.primvars.a, m.primvars.a_fallback) == (source.a, source.a_fallback)
        if not (rgb and a):
            lost = (m.rgb_inputs if not rgb else ()) + (m.a_inputs if not a else ())
            log.warn(f"{path}: material {m.path} reads other primvars than the mesh's other "
                     f"materials (one float3 and one float primvar per mesh); its {', '.join(lost)} "
                     "get their readers' fallbacks")
        return Group(group.start, group.count, group.material,
                     (PRIMVAR_RGB if rgb else 0) | (PRIMVAR_A if a else 0))

    def material_groups(self, arrays: MeshArrays, default: int, subsets: list):
        """Triangles sorted by material: GeomSubsets of family materialBind override the mesh's."""
        count = arrays.indices.shape[0]
        if arrays.tri_face is None or not subsets:
            return arrays.indices, (Group(0, count, default),), arrays.tri_face
        # the authored faces (subsets name those), not only the ones that made triangles
        counts = UsdGeom.Mesh(subsets[0][0].GetPrim().GetParent()).GetFaceVertexCountsAttr().Get(
            self.time)
        authored = len(counts) if counts is not None else 0
        n_faces = max(int(arrays.tri_face.max()) + 1, authored)
        face_material = np.full(n_faces, default, dtype=np.int64)
        for subset, index in subsets:
            faces = np.asarray(subset.GetIndicesAttr().Get(self.time) or [], dtype=np.int64)
            inside = (faces >= 0) & (faces < n_faces)
            if not inside.all():
                log.warn(f"{subset.GetPath()}: indices outside the mesh's {n_faces} faces (0 to "
                         f"{n_faces - 1}) are ignored", True)
                faces = faces[inside]
            face_material[faces] = default if index is None else index
        tri_material = face_material[arrays.tri_face]
        order = np.argsort(tri_material, kind="stable")
        values, starts, counts = np.unique(tri_material[order], return_index=True, return_counts=True)
        groups = tuple(Group(int(s), int(c), int(v)) for v, s, c in zip(values, starts, counts,
                                                                        strict=True))
        return np.ascontiguousarray(arrays.indices[order]), groups, arrays.tri_face[order]


def _check_clipping_planes(prim: Usd.Prim, time: Usd.TimeCode) -> None:
    """The GPU clips by MAX_CLIP_PLANES planes at most (camera.py keeps the first ones): say so
    rather than drop the rest quietly (a limit of usdrender, not a broken stage)."""
    planes = UsdGeom.Camera(prim).GetClippingPlanesAttr().Get(time)
    if planes is not None and len(planes) > MAX_CLIP_PLANES:
        log.warn(f"{prim.GetPath()}.clippingPlanes: {len(planes)} planes; the first "
                 f"{MAX_CLIP_PLANES} clip (the GPU's gl_ClipDistance slots), the rest are ignored")


@contextmanager
def _collector_paused() -> Iterator[None]:
    """Python's cyclic garbage collector off while the walk makes its thousands of small,
    acyclic objects (a Mesh, its Groups and arrays per prim): its 54 collections, one of them a
    full one over every object in the process, took about a fifth of the main thread's CPU
    time on 1,000 meshes. Cycles made meanwhile are collected when it is back on."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def extract_scene(stage: Usd.Stage, time: Usd.TimeCode, camera: str | None = None,
                  force_headlight: bool = False, stage_path: str = "",
                  purposes: tuple[str, ...] = DEFAULT_PURPOSES,
                  texture_files: TextureFiles | None = None,
                  material_purpose: str = DEFAULT_MATERIAL_PURPOSE,
                  framing_bounds: tuple[np.ndarray, np.ndarray] | None = None,
                  mesh_cache: StaticMeshCache | None = None, complexity: str = "low",
                  velocity_base: Usd.TimeCode | None = None) -> Scene:
    """``texture_files`` is shared between frames so each texture file is read once;
    ``material_purpose``: preview (as Storm), full or all (MATERIAL_PURPOSES);
    ``framing_bounds``: what a stage without a camera is framed by (default: this time's
    bounds; a frame range passes the union over its frames so the framing does not move);
    ``mesh_cache``: a frame range's static meshes (scene/mesh_cache.py);
    ``complexity``: usdrecord's refinement complexity (low draws subdivision surfaces' control
    cages; medium, high and veryhigh refine them 1, 2 and 3 times: scene/subdivision.py);
    ``velocity_base``: the frame whose PointInstancer samples a scene at a shutter time moves
    by their velocities (scene/motion.py), so that their instances match the frame's."""
    walker = _Walker(stage, time, purposes, texture_files, material_purpose, mesh_cache,
                     subdivision.refine_level(complexity), velocity_base)
    with _collector_paused(), gil_handed_over():
        walker.walk(stage.GetPseudoRoot(), IDENTITY[None], None, False, True)
        walker.finish()
    for type_name, count in sorted(walker.skipped.items()):
        log.warn(f"{count} {type_name} prim(s) skipped: type not supported yet")
    if walker.subdivided:
        log.warn(f"{len(walker.subdivided)} subdivision mesh(es) render their control cage "
                 f"(first: {walker.subdivided[0]}); --complexity medium, high or veryhigh "
                 "refines them")
    if walker.skel_in_instances:
        log.warn(f"{walker.skel_in_instances} SkelRoot(s) inside instance prototypes: their "
                 "meshes are drawn in their bind pose")
    if walker.instanced_lights:
        log.warn(f"{walker.instanced_lights} light(s) inside instance prototypes skipped")
    meshes, bounds = _near_enough(list(walker.meshes.values()))
    relabel = walker.labels.sort_by_path()
    for mesh in meshes:
        if mesh.instance_labels is not None:
            mesh.instance_labels = relabel(mesh.instance_labels)
    if not meshes and not walker.hidden:
        raise InputError(f"{stage_path or stage.GetRootLayer().identifier}: "
                         "stage has no renderable geometry")

    up_axis = str(UsdGeom.GetStageUpAxis(stage))
    chosen = find_camera(stage, camera) if camera else walker.cameras[0] if walker.cameras else None
    if chosen is not None:
        cam = extract_camera(chosen, time, walker.xforms)
        _check_clipping_planes(chosen, time)
    else:
        cam = framing_camera(*(bounds if framing_bounds is None else framing_bounds), up_axis)
    check_camera(cam)
    lights = list(drop_invalid(LightSet.from_lights(walker.lights)))
    lit = bool(lights) or any(dome.emits for dome in walker.domes)
    if not lit and not force_headlight:
        log.warn("stage has no lights; using a camera headlight (--headlight forces it)")
    if force_headlight or not lit:
        lights.append(headlight(cam))
    metadata = {
        "stage": stage_path,
        "time": "default" if time.IsDefault() else float(time.GetValue()),
        "up_axis": up_axis,
        "meters_per_unit": float(UsdGeom.GetStageMetersPerUnit(stage)),
        "purposes": sorted(walker.purposes),
    }
    scene = Scene(meshes, walker.materials.materials, LightSet.from_lights(lights), cam, bounds,
                  metadata)
    scene.texture_files = walker.materials.files
    scene.domes = tuple(walker.domes)
    scene.ies_profiles = walker.light_assets.ies_profiles
    scene.light_textures = walker.light_assets.textures
    scene.light_texture_peaks = walker.light_assets.texture_peaks
    scene.skeletons = walker.skeletons.summary(walker.skel_roots)
    scene.instance_labels = walker.labels
    return scene
