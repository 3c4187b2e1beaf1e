"""The second and later bounces of the indirect light, in numpy (docs/lights.md, "Indirect
light"): surfels spread over every opaque surface of the scene by area, lit by the reflective
shadow maps' virtual point lights (the first bounce), then a radiosity solve among themselves,
truncated at the asked number of bounces. The surfels carry bounces 2 and later to the shading
passes as virtual point lights of their own (usdrender/gpu/indirect_maps.py).

Why surfels and not the VPLs alone: the reflective shadow maps hold only the surfaces a light
sees, so a solve among them misses every surface lit by bounce alone (the walls and ceiling of a
room lit through its door), which is where the second bounce matters most. The transfer between
patches is the kernel the shaders gather with (shaders/common/indirect.glsl), without
visibility, as the first bounce has none, but for the near field of a join: nearer than
NEAR_FIELD patch sides the source is a square whose form factor is integrated exactly (the
shaders do the same for the maps' texels around a pixel's own, a fixed few per map, and keep
the point kernel for the surfels' VPLs: docs/lights.md, "Near field of the gather")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdrender.scene.transparency import is_transparent

GOLDEN = 1.32471795724474602596  # the plastic number: R2's low-discrepancy sequence
# as the shader: a receiver a hair off a source's plane counts as in it, the hair 1e-4 of the
# distance (the shader adds 0.02 of the patch's side for a depth buffer's imprecision, which
# the surfels' exact positions lack)
PLANE_MARGIN = 1e-4
# patch sides: nearer than this a source is a square integrated exactly (patch_form_factor)...
NEAR_FIELD = 2.0
# ... where the planes meet at more than 45 degrees (n . n_p above -cos 45): a join. Nearly
# facing planes keep the coaxial bound, exact for them
NEAR_FACING = -0.7


@dataclass(frozen=True)
class Patches:
    """Diffuse patches: (N, 3) position, unit normal and RGB albedo (or flux), (N,) area."""

    position: np.ndarray
    normal: np.ndarray
    value: np.ndarray
    area: np.ndarray

    def __len__(self) -> int:
        return len(self.area)


def _arcs(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 3) the vector form factor of great-circle arcs a -> b (times 2 pi): their unit
    normal times their angle."""
    c = np.cross(a, b)
    s = np.linalg.norm(c, axis=-1, keepdims=True)
    angle = np.arctan2(s, np.einsum("...k,...k->...", a, b)[..., None])
    return c * np.where(s > 1e-20, angle / np.maximum(s, 1e-30), 0.0)


def patch_form_factor(c: np.ndarray, normal: np.ndarray, source_normal: np.ndarray,
                      area: np.ndarray) -> np.ndarray:
    """(M,) the form factor / A at receivers of normal ``normal`` of squares of ``area`` centred
    ``c`` from them (all (M, 3) but ``area``), in the planes of ``source_normal``, two sides along
    each receiver's horizon so that its clipping leaves a rectangle: the exact irradiance per unit
    flux of a Lambertian square patch: the point kernel's limit far away, 1/2 at contact
    beside a perpendicular patch."""
    t1 = np.cross(normal, source_normal)
    l2 = np.einsum("mk,mk->m", t1, t1)
    # parallel planes: any side will do
    helper = np.where((np.abs(source_normal[:, 0]) < 0.9)[:, None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    other = np.cross(source_normal, helper)
    t1 = np.where((l2 > 1e-8)[:, None], t1, other)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(source_normal, t1)
    h = 0.5 * np.sqrt(area)
    a = np.einsum("mk,mk->m", normal, c)
    b = h * np.einsum("mk,mk->m", normal, t2)  # heights above the receiver's plane: a + v b
    visible = np.maximum(a - b, a + b) > 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        cut = np.where(b != 0.0, -a / b, 0.0)
    v0 = np.where(a - b < 0.0, cut, -1.0)
    v1 = np.where(a + b < 0.0, cut, 1.0)
    u, w = h[:, None] * t1, h[:, None] * t2
    corners = [c - u + v0[:, None] * w, c + u + v0[:, None] * w, c + u + v1[:, None] * w,
               c - u + v1[:, None] * w]
    unit = [q / np.maximum(np.linalg.norm(q, axis=1, keepdims=True), 1e-30) for q in corners]
    F = sum(_arcs(unit[i], unit[(i + 1) % 4]) for i in range(4)) / (2.0 * np.pi)
    return np.where(visible, np.abs(np.einsum("mk,mk->m", F, normal)), 0.0) / area


def transfer(position: np.ndarray, normal: np.ndarray, sources: Patches) -> np.ndarray:
    """(R, S) irradiance at receivers (``position``, ``normal``: (R, 3)) per unit flux of each
    source patch: cos_p cos_x / (d^2 (pi d^2 + A)) with the cosines times d (the shader's
    indirect_irradiance), and nearer than NEAR_FIELD patch sides, where the planes meet at a
    join (NEAR_FACING), the square patch's exact form factor; 0 behind either patch or in the
    source's plane."""
    d = position[:, None, :] - sources.position[None, :, :]
    d2 = np.einsum("rsk,rsk->rs", d, d)
    cos_p = np.maximum(0.0, np.einsum("rsk,sk->rs", d, sources.normal) - PLANE_MARGIN * np.sqrt(d2))
    cos_x = np.maximum(0.0, -np.einsum("rsk,rk->rs", d, normal))
    with np.errstate(divide="ignore", invalid="ignore"):
        k = cos_p * cos_x / np.maximum(d2 * (np.pi * d2 + sources.area[None, :]), 1e-30)
    near = (d2 < NEAR_FIELD**2 * sources.area[None, :]) & (cos_p > 0.0) & (
        normal @ sources.normal.T > NEAR_FACING)
    r, s = np.nonzero(near)
    k[r, s] = patch_form_factor(-d[r, s], normal[r], sources.normal[s], sources.area[s])
    return k


def irradiance(position: np.ndarray, normal: np.ndarray, sources: Patches) -> np.ndarray:
    """(R, 3) irradiance at the receivers from source patches whose ``value`` is their flux."""
    return transfer(position, normal, sources) @ sources.value


def later_bounces(surfels: Patches, first: Patches, bounces: int,
                  sky: np.ndarray | None = None, sky_from: int = 1) -> np.ndarray:
    """(S, 3) flux the surfels (``value``: albedo) reflect over bounces 2 .. ``bounces`` of
    the light lit by ``first`` (the first bounce's patches, ``value``: their reflected flux),
    and over bounces ``sky_from`` .. ``bounces`` of the light ``sky`` ((S, 3) irradiance at
    each surfel from the domes, what it sees of them; ``sky_from`` 2 where the shading passes
    take the domes' first bounce from the occlusion's maps): the Neumann series of the
    radiosity system truncated where a path tracer with that many bounces stops (Jacobi
    iterations: the k-th term is exactly the k-th bounce)."""
    total = np.zeros((len(surfels), 3))
    if not len(surfels):
        return total
    reflect = surfels.value * surfels.area[:, None]  # rho A: irradiance to reflected flux
    # (the flux of a first bounce, the bounces after it, the terms left out at the start)
    series = []
    if bounces >= 2 and len(first):
        series.append((reflect * irradiance(surfels.position, surfels.normal, first), bounces - 2, 0))
    if sky is not None and bounces >= sky_from:
        series.append((reflect * sky, bounces - 1, sky_from - 1))
    if not series:
        return total
    between = transfer(surfels.position, surfels.normal, Patches(
        surfels.position, surfels.normal, surfels.value, surfels.area))
    for flux, more, skip in series:
        for k in range(more + 1):
            if k:
                flux = reflect * (between @ flux)
            if k >= skip:
                total += flux
    return total


def _r2(count: int) -> np.ndarray:
    """(count, 2) points of the R2 sequence in [0, 1)^2: consecutive points spread evenly."""
    k = np.arange(1, count + 1, dtype=np.float64)[:, None]
    alpha = np.array([1.0 / GOLDEN, 1.0 / GOLDEN**2])
    return (0.5 + k * alpha) % 1.0


# triangles (times instances) whose corners one step of the area pass holds: bounded memory
# however many instances a PointInstancer has (1e9 instanced triangles would be 72 GB at once)
CHUNK_TRIANGLES = 1 << 18


@dataclass(frozen=True)
class _Mesh:
    """One mesh's opaque triangles in its local space and its instances."""

    corners: np.ndarray  # (T, 3, 4) homogeneous local corners
    albedo: np.ndarray  # (T, 3, 3) corner albedos
    double_sided: bool
    instances: np.ndarray  # (N, 4, 4) row-vector transforms

    def world(self, instances: slice) -> tuple[np.ndarray, np.ndarray]:
        """(n, T, 3, 3) world corners of ``instances`` and (n, T) twice the triangles' areas
        times the sign that makes the corners' cross product their front face's normal."""
        xforms = self.instances[instances]
        world = np.einsum("tck,nkj->ntcj", self.corners, xforms)[..., :3]
        return world, np.sign(np.linalg.det(xforms[:, :3, :3]))

    def areas(self, instances: slice) -> np.ndarray:
        """(n,) area of each of ``instances``, back faces of a double-sided mesh counted."""
        world, _ = self.world(instances)
        cross = np.cross(world[:, :, 1] - world[:, :, 0], world[:, :, 2] - world[:, :, 0])
        return 0.5 * np.linalg.norm(cross, axis=-1).sum(axis=1) * (2.0 if self.double_sided else 1.0)


def _albedo(material, colour) -> np.ndarray:
    """The diffuse albedo of a diffuse colour (the material's constant or its primvar's), as
    shaders/rsm.frag takes it: a metal reflects no diffuse light."""
    albedo = np.clip(np.asarray(colour, np.float64), 0.0, 1.0)
    if not material.use_specular_workflow:
        albedo = albedo * (1.0 - np.clip(material.metallic, 0.0, 1.0))
    return albedo


def _meshes(scene, transparent_opaque: bool) -> list[_Mesh]:
    """Every mesh's opaque triangles with their corner albedos, unexpanded by its instances."""
    meshes = []
    for mesh in scene.meshes:
        if not len(mesh.indices) or not len(mesh.instances):
            continue
        keep = np.zeros(len(mesh.indices), bool)
        tri_albedo = np.zeros((len(mesh.indices), 3, 3))
        for group in mesh.groups:
            material = scene.materials[group.material]
            if is_transparent(material) and not transparent_opaque:
                continue
            span = slice(group.start, group.start + group.count)
            keep[span] = True
            primvar = "diffuseColor" in material.rgb_inputs and len(mesh.colors)
            tri_albedo[span] = _albedo(material, mesh.colors[mesh.indices[span], :3] if primvar
                                       else material.diffuse_color)
        if not keep.any():
            continue
        local = np.c_[mesh.positions.astype(np.float64), np.ones(len(mesh.positions))]
        meshes.append(_Mesh(local[mesh.indices[keep]], tri_albedo[keep], bool(mesh.double_sided),
                            np.asarray(mesh.instances, np.float64)))
    return meshes


def _instance_areas(mesh: _Mesh) -> np.ndarray:
    """(N,) each instance's area, a chunk of instances at a time."""
    step = max(1, CHUNK_TRIANGLES // len(mesh.corners))
    return np.concatenate([mesh.areas(slice(i, i + step))
                           for i in range(0, len(mesh.instances), step)])


def _place(mesh: _Mesh, instance: int, offsets: np.ndarray, uv: np.ndarray) -> tuple:
    """Surfels at area ``offsets`` into one instance (its front faces, then a double-sided
    mesh's back faces, in triangle order): position, normal and albedo, (k, 3) each."""
    world, sign = mesh.world(slice(instance, instance + 1))
    world = world[0]
    cross = np.cross(world[:, 1] - world[:, 0], world[:, 2] - world[:, 0])
    twice = np.linalg.norm(cross, axis=1)
    normal = cross * (sign[0] / np.maximum(twice, 1e-30))[:, None]
    faces = np.r_[np.arange(len(twice)), np.arange(len(twice))] if mesh.double_sided else \
        np.arange(len(twice))
    face_sign = np.r_[np.ones(len(twice)), -np.ones(len(faces) - len(twice))]
    cumulative = np.cumsum(0.5 * twice[faces])
    pick = np.minimum(np.searchsorted(cumulative, offsets, side="right"), len(faces) - 1)
    u, v = uv.T
    flip = u + v > 1.0
    u, v = np.where(flip, 1.0 - u, u), np.where(flip, 1.0 - v, v)
    tri = faces[pick]
    weights = np.stack([1.0 - u - v, u, v], axis=1)
    return (np.einsum("sc,sck->sk", weights, world[tri]),
            normal[tri] * face_sign[pick, None],
            np.einsum("sc,sck->sk", weights, mesh.albedo[tri]))


def sample_surfels(scene, count: int, transparent_opaque: bool = False) -> Patches:
    """``count`` surfels over the scene's opaque surfaces, each of an equal share of the area:
    systematic sampling along the cumulative area of the instances, then of the triangles of
    each instance that gets a surfel (so every triangle gets its share within one surfel, and
    the memory is one instance's triangles, not every instance's), at R2 points inside each (so
    one triangle's surfels spread evenly). The normal is the front face's (counter-clockwise);
    a double-sided triangle counts twice, once per face. The albedo is the material's constant
    diffuse colour or its primvar reader's, interpolated (textures are not read, as in the
    reflective shadow maps). Transparent surfaces bounce no light unless
    ``transparent_opaque`` (a pipeline drawing them opaque)."""
    empty = Patches(*(np.zeros((0, 3)),) * 3, np.zeros(0))
    meshes = _meshes(scene, transparent_opaque) if count > 0 else []
    if not meshes:
        return empty
    areas = [_instance_areas(mesh) for mesh in meshes]
    owner = np.concatenate([np.full(len(a), i) for i, a in enumerate(areas)])
    instance = np.concatenate([np.arange(len(a)) for a in areas])
    cumulative = np.cumsum(np.concatenate(areas))
    total = cumulative[-1]
    if total <= 0.0:
        return empty
    along = (np.arange(count) + 0.5) * (total / count)
    block = np.minimum(np.searchsorted(cumulative, along, side="right"), len(cumulative) - 1)
    begins = cumulative - np.concatenate(areas)
    uv = _r2(count)
    parts = [np.zeros((count, 3)) for _ in range(3)]
    for b in np.unique(block):
        mine = np.flatnonzero(block == b)
        placed = _place(meshes[owner[b]], int(instance[b]), along[mine] - begins[b], uv[mine])
        for part, values in zip(parts, placed, strict=True):
            part[mine] = values
    return Patches(*parts, np.full(count, total / count))
