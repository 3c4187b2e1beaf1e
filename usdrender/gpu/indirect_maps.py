"""Reflective shadow maps on the GPU (docs/lights.md, "Indirect light"): per shadowed light, a
small map of what the light sees (world position, normal, reflected flux: diffuse albedo x the
light's power through the texel), turned into virtual point lights that the shading passes
gather through shaders/common/indirect.glsl.

One object per indirect_maps pass, kept by the session. ``prepare`` renders the maps again only
when the scene's buffers, the shadow plan's views of the lights or the settings change. The
maps are an atlas of three RGBA32F targets, one tile per view; they are read back (a few
thousand texels) and the lit texels packed into a uniform block (llvmpipe reads a uniform block
indexed by a loop counter once per draw, a storage buffer once per lane)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import moderngl
import numpy as np

from usdrender.gpu.binder import BUFFER_BINDINGS, Program
from usdrender.gpu.brdf_lut import brdf_texture
from usdrender.gpu.depth_layers import DepthLayers
from usdrender.gpu.shadow_plan import (
    CUBE_FACES,
    HEMISPHERE_HALF_ANGLE,
    look_along,
    perspective,
    visibility_map,
)
from usdrender.gpu.sky_visibility import SkyMaps, own_sky_maps, sky_fraction
from usdrender.scene.envmap import sh9_basis
from usdrender.scene.radiosity import Patches, later_bounces, sample_surfels
from usdrender.scene.types import DISK, DISTANT, RECT

MAX_VPLS = 1024  # shaders/common/indirect.glsl: three vec4 arrays of this length (48 KiB)
ATLAS_COLUMNS = 16
NESTED = 0.5  # a distant light's nested map over the camera's box, where it is this or less across
SEED = 20050403  # the thinning of more lit texels than MAX_VPLS: the same frame, the same VPLs


@dataclass(frozen=True)
class RsmView:
    """One tile of the atlas: the light (its row in the Lights buffer and its intensity), the
    view (world to clip), and the footprint of a texel: its world area across an orthographic
    view, or its solid angle at the centre of a perspective one (times cos^3 off the axis)."""

    light_row: int
    intensity: tuple[float, float, float]
    view_projection: np.ndarray
    size: int
    ortho: bool
    texel_area: float
    axis: tuple[float, float, float]  # a perspective view's forward direction
    nested: np.ndarray | None = None  # the world to clip of a view whose footprint this one leaves out


def rsm_views(scene, plan, packed_index: np.ndarray, size: int, seen=None) -> list[RsmView]:
    """The views of the shadow plan's lights. Per distant light, an orthographic view over the
    whole scene (so surfaces off screen bounce light too), and, where ``seen`` (the box of what
    the camera sees: IndirectMapsPass.seen_box) is at most half as wide, a nested one over it
    (the outer view's texels inside its footprint left out), so the bounce near the camera
    comes from VPLs as fine as the view, not the scene, allows. The plan's own perspective
    views (spots, rects, disks) and cube faces (spheres, cylinders, at half the size) for the
    others."""
    lights = scene.lights
    exposure = scene.camera.exposure_scale
    bounds = scene.bounds
    seen = bounds if seen is None else seen
    views: list[RsmView] = []
    for shadowed in plan.lights:
        i = shadowed.index
        intensity = tuple(float(c) for c in lights.color[i] * lights.radiant[i] * exposure)
        row = int(packed_index[i])
        if lights.kind[i] == DISTANT:
            outer = visibility_map(-lights.direction[i], bounds, bounds, size)
            inner = visibility_map(-lights.direction[i], seen, bounds, size)
            nested = inner.texel <= NESTED * outer.texel
            views.append(RsmView(row, intensity, outer.view_projection, size, True, outer.texel ** 2,
                                 (0.0, 0.0, 0.0), inner.view_projection if nested else None))
            if nested:
                views.append(RsmView(row, intensity, inner.view_projection, size, True,
                                     inner.texel ** 2, (0.0, 0.0, 0.0)))
            continue
        if lights.kind[i] in (RECT, DISK) and hemisphere_map(shadowed.maps):
            views.extend(hemicube_views(row, intensity, shadowed.maps[0], lights.position[i], size))
            continue
        for m in shadowed.maps:
            side = max(2, size // 2) if m.cube else size
            tan_half = 0.5 * m.texel * m.size  # the view's half angle (shadow_maps.pack_records)
            inverse = np.linalg.inv(m.view_projection)
            centre = inverse @ np.array([0.0, 0.0, 0.5, 1.0])
            axis = centre[:3] / centre[3] - lights.position[i]
            axis /= np.linalg.norm(axis)
            views.append(RsmView(row, intensity, m.view_projection, side, False,
                                 (2.0 * tan_half / side) ** 2, tuple(float(a) for a in axis)))
    return views


def hemisphere_map(maps) -> bool:
    """Whether a light's shadow maps are the one perspective map of an unshaped (or widely
    shaped) rect or disk light, over HEMISPHERE_HALF_ANGLE of its axis (shadow_plan.local_maps)."""
    if len(maps) != 1 or maps[0].cube or maps[0].ortho:
        return False
    return 0.5 * maps[0].texel * maps[0].size >= 0.999 * math.tan(HEMISPHERE_HALF_ANGLE)


def hemicube_views(row: int, intensity, m, position: np.ndarray, size: int) -> list[RsmView]:
    """A rect or disk light's five cube faces around its axis (the back one sees nothing it
    emits toward), 90 degrees each and ``size`` / 2 texels a side, for its whole hemisphere:
    its shadow map ``m`` reaches 75 degrees from the axis (shadow_plan.HEMISPHERE_HALF_ANGLE),
    and what the light grazes beyond (a room's walls near its ceiling) bounces light too."""
    a, b = m.depth_to_distance  # perspective_depth_to_distance: far = a / b
    far = a / b
    near = b * far / (1.0 + b)
    forward = np.cross(m.up, m.right)  # look_along: the view's -z is forward
    basis = np.stack([m.right, m.up, -forward], axis=1)  # light space (x right, y up, z back)
    side = max(2, size // 2)
    projection = perspective(1.0, near, far)
    views = []
    for face_forward, face_up in CUBE_FACES:
        f = basis @ np.asarray(face_forward, np.float64)
        if f @ forward < -0.5:
            continue  # the face behind the emitter
        up = basis @ np.asarray(face_up, np.float64)
        vp = projection @ look_along(position, f, np.cross(f, up), up)
        views.append(RsmView(row, intensity, vp, side, False, (2.0 / side) ** 2,
                             tuple(float(c) for c in f)))
    return views


def pack_vpls(position: np.ndarray, normal: np.ndarray, flux: np.ndarray,
              limit: int = MAX_VPLS) -> tuple[np.ndarray, int]:
    """The first bounce's VPLs from the atlas' texels (N, 4) each, as a (3, count, 4) block:
    the texels with flux, thinned to ``limit`` at random with their flux scaled up to keep the
    sum's expectation."""
    lit = np.flatnonzero(flux[:, :3].max(axis=1) > 0.0)
    scale = 1.0
    if lit.size > limit:
        rng = np.random.default_rng(SEED)
        scale = lit.size / limit
        lit = np.sort(rng.choice(lit, limit, replace=False))
    block = np.zeros((3, lit.size, 4), np.float32)
    block[0] = position[lit]
    block[1] = normal[lit]
    block[2] = flux[lit] * scale
    return block, lit.size


def sky_irradiance(surfels: Patches, sh: np.ndarray, sky: SkyMaps) -> np.ndarray:
    """(S, 3) the domes' irradiance at the surfels: the SH irradiance of their normals (``sh``:
    DomeLighting's, cosine and exposure in) times the share of the sky they see in ``sky``'s
    maps (sky_visibility.sky_fraction)."""
    fraction = sky_fraction(surfels.position, surfels.normal, sky)
    return np.maximum(sh9_basis(surfels.normal) @ sh, 0.0) * fraction[:, None]


def atlas_tiles(views: list[RsmView], count: int) -> np.ndarray:
    """(count,) the view of each texel of the atlas ``_render`` draws (-1: outside every
    view's square), in the order its textures read back."""
    side = max(v.size for v in views)
    columns = min(len(views), ATLAS_COLUMNS)
    width = columns * side
    y, x = np.divmod(np.arange(count), width)
    tile = (y // side) * columns + x // side
    inside = np.array([v.size for v in views])[np.minimum(tile, len(views) - 1)]
    ok = (tile < len(views)) & (x % side < inside) & (y % side < inside)
    return np.where(ok, tile, -1)


def leave_out_nested(views: list[RsmView], position: np.ndarray, normal: np.ndarray,
                     flux: np.ndarray, tiles: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The atlas' texels with the flux of each outer view's texels inside its nested view's
    footprint set to 0 (the nested view has them, finer), so no surface bounces twice.
    ``tiles``: atlas_tiles of the views, if the caller has them."""
    tiles = atlas_tiles(views, len(position)) if tiles is None else tiles
    flux = flux.copy()
    for k, view in enumerate(views):
        if view.nested is None:
            continue
        mine = np.flatnonzero(tiles == k)
        clip = np.c_[position[mine, :3], np.ones(len(mine))] @ view.nested.T
        inside = np.all(np.abs(clip[:, :2]) < clip[:, 3:4], axis=1)
        flux[mine[inside]] = 0.0
    return position, normal, flux


# a neighbour in the map lies in a texel's plane: normals within FLAT_COS (fading over
# FLAT_FADE) and the offset between them within FLAT_SLOPE of its length off the plane
FLAT_COS, FLAT_FADE, FLAT_SLOPE = 0.98, 0.015, 0.02


def flat_texels(position: np.ndarray, normal: np.ndarray, tiles: np.ndarray) -> np.ndarray:
    """(H, W) how flat each texel of the atlas' (H, W, 4) maps is, 0 to 1: the most of its four
    neighbours in the same view that lies in its plane with its normal. The gather's near field
    treats a texel as the flat square it stands for only as far as it is one: a sphere's texels
    (smooth normals over a curved surface) would light the sphere itself and the floor beside it
    through squares that stick out of it (a bright patch under the default scene's spheres)."""
    flat = np.zeros(tiles.shape, np.float32)
    n, p = normal[..., :3], position[..., :3]
    lit = (tiles >= 0) & (np.abs(n).sum(axis=-1) > 0.0)
    for axis, step in ((0, 1), (0, -1), (1, 1), (1, -1)):
        n2, p2 = np.roll(n, step, axis), np.roll(p, step, axis)
        same = lit & np.roll(lit, step, axis) & (np.roll(tiles, step, axis) == tiles)
        edge = [slice(None)] * 2
        edge[axis] = 0 if step == 1 else -1  # np.roll wraps the opposite edge in
        same[tuple(edge)] = False
        delta = p2 - p
        length = np.linalg.norm(delta, axis=-1)
        aligned = np.clip((np.einsum("hwk,hwk->hw", n, n2) - FLAT_COS) / FLAT_FADE, 0.0, 1.0)
        off = np.abs(np.einsum("hwk,hwk->hw", n, delta)) / np.maximum(length, 1e-30)
        coplanar = np.clip(1.0 - off / FLAT_SLOPE, 0.0, 1.0)
        flat = np.maximum(flat, np.where(same, aligned * coplanar, 0.0))
    return flat


def block_bytes(*parts: np.ndarray) -> tuple[bytes, int]:
    """The uniform block's bytes (shaders/common/indirect.glsl) of (3, n, 4) VPL blocks, one
    after the other, and their count."""
    block = np.zeros((3, MAX_VPLS, 4), np.float32)
    count = 0
    for part in parts:
        block[:, count:count + part.shape[1]] = part
        count += part.shape[1]
    return block.tobytes(), count


def surfel_vpls(surfels: Patches, first: np.ndarray, bounces: int,
                sky: np.ndarray | None = None, sky_from: int = 1) -> np.ndarray:
    """The surfels as VPLs of bounces 2 .. ``bounces`` (a (3, n, 4) block; those that carry
    no flux are left out), lit by the first bounce's block ``first``, and of bounces
    ``sky_from`` .. ``bounces`` of the domes' light, ``sky`` the irradiance they see of it
    (None: none)."""
    sources = Patches(first[0, :, :3].astype(np.float64), first[1, :, :3].astype(np.float64),
                      first[2, :, :3].astype(np.float64), first[0, :, 3].astype(np.float64))
    flux = later_bounces(surfels, sources, bounces, sky, sky_from)
    lit = np.flatnonzero(flux.max(axis=1) > 0.0)
    block = np.zeros((3, lit.size, 4), np.float32)
    block[0, :, :3], block[0, :, 3] = surfels.position[lit], surfels.area[lit]
    block[1, :, :3] = surfels.normal[lit]
    block[2, :, :3] = flux[lit]
    return block


class IndirectMaps:
    def __init__(self, ctx: moderngl.Context, programs=None):
        """``programs``: unused (a Resource's maker receives the session's cache)."""
        self.ctx = ctx
        self.layers = DepthLayers(ctx)  # the casters' culled draw commands
        self.buffer = ctx.buffer(reserve=3 * MAX_VPLS * 16)
        self.atlas: tuple = (None, None)  # (size, (position, normal, flux, depth, framebuffer))
        self.key = None
        self.count = 0
        self.enabled = True  # bench frame turns the indirect light off to time it
        self.vpls = (np.zeros((0, 4)),) * 3  # position, normal, flux of the last maps (numpy)
        self.surfels: tuple = (None, None)  # (scene key, Patches): resampled when the scene changes
        self.lit: tuple = (None, None)  # (key, the lights' atlas texels): kept while they stand still
        self.own: tuple = (None, None)  # (scene key, SkyMaps): the sky maps of its own, if any
        self.ms = 0.0
        self.stats: dict = {"vpls": 0}
        # the near field's textures (common/indirect.glsl): the maps' texels and their views
        self.near: tuple = (None, None, 0)  # (texels, views, view count)
        self.brdf = brdf_texture(ctx)  # the specular lobe's split sum (common/indirect.glsl)

    def prepare(self, context, shadows, settings, transparent_opaque: bool, seen=None,
                dome=None, visibility=None) -> bool:
        """Render the maps unless they were made for the same scene, lights and settings
        (``settings``: the pass's IndirectSettings); ``shadows``: this frame's ShadowMaps (their
        plan names the lights and views); ``seen``: the box of what the camera sees, if known;
        ``dome``: the DomeLighting whose light bounces (``settings.dome``), else None, and
        ``visibility``: the dome occlusion's DomeVisibility, whose maps give the surfels' sky
        (else None: the pass draws its own). With ``settings.bounces`` above 1 or a dome, the
        surfels' solve follows the maps."""
        gpu = context.scene
        size = settings.size
        views = rsm_views(gpu.scene, shadows.plan, gpu.packed_light_index, size,
                          seen) if shadows else []
        lit_key = (id(gpu), gpu.generation, size, transparent_opaque,
                   tuple((v.light_row, v.intensity, v.view_projection.tobytes(), v.size) for v in views))
        shared = visibility if visibility is not None and visibility.count > 0 else None
        # the own sky maps follow the scene's bounds (its generation, in lit_key); the shared
        # ones are new with each rendering of the occlusion's maps
        sky_key = None if dome is None else (dome.sh.tobytes(), None if shared is None else
                                             (id(shared), shared.renders, shared.bounces))
        key = (lit_key, settings.bounces, settings.surfels, sky_key)
        if key == self.key:
            return False
        start = time.perf_counter()
        if self.lit[0] != lit_key:
            texels = None
            if views:
                texels = leave_out_nested(views, *self._render(context, views, transparent_opaque))
            self.lit = (lit_key, texels)
            self._near_textures(views, texels)
        texels = self.lit[1]
        sky = None
        if dome is not None:
            sky = shared.sky_maps() if shared is not None else self._own_sky(context, transparent_opaque)
        solve = (texels is not None and settings.bounces > 1) or sky is not None
        surfels = self._surfels(gpu, settings, transparent_opaque) if solve else None
        first_limit = MAX_VPLS - (len(surfels) if surfels is not None else 0)
        none = np.zeros((3, 0, 4))
        first = pack_vpls(*texels, first_limit)[0] if texels is not None else none
        later = none
        if surfels is not None:
            irradiance = None if sky is None else sky_irradiance(surfels, dome.sh, sky)
            # the occlusion's maps carry their occluders' radiance: the shading passes take the
            # domes' first bounces per pixel from them, the surfels the later ones
            sky_from = 1 + (shared.bounces if shared is not None else 0)
            later = surfel_vpls(surfels, first, settings.bounces, irradiance, sky_from)
        data, count = block_bytes(first, later)
        self.vpls = tuple(np.concatenate([first, later], axis=1))
        self.buffer.write(data)
        self.key, self.count = key, count
        self.ms = (time.perf_counter() - start) * 1000.0
        own = dome is not None and shared is None
        self.stats = {"vpls": count, "surfel_vpls": later.shape[1], "views": len(views),
                      "sky_views": len(self.own[1].directions) if own else 0,
                      "sky_maps": None if dome is None else "own" if own else "dome_visibility",
                      "size": size, "bounces": settings.bounces, "ms": round(self.ms, 3)}
        return True

    def _near_textures(self, views: list[RsmView], texels) -> None:
        """The maps' texels (position, normal and flux stacked, the nested views' left-out
        texels at 0) and per view its world to clip and its tile, for the gather's near field
        (common/indirect.glsl); the textures are kept while their sizes are."""
        if texels is None:
            self.near = (*self.near[:2], 0)
            return
        width, height = self.atlas[0]
        position, normal, flux = (np.asarray(t, np.float32).reshape(height, width, 4) for t in texels)
        normal = normal.copy()
        tiles = atlas_tiles(views, width * height).reshape(height, width)
        normal[..., 3] = flat_texels(position, normal, tiles)  # the near field's squares: flat ones
        stacked = np.concatenate([position, normal, flux])
        columns = min(len(views), ATLAS_COLUMNS)
        side = max(v.size for v in views)
        rows = np.zeros((len(views), 5, 4), np.float32)
        for k, view in enumerate(views):
            rows[k, :4] = view.view_projection  # its rows: the shader dots them with the point
            rows[k, 4, :3] = ((k % columns) * side, (k // columns) * side, view.size)
        textures = []
        for old, data, size in zip(self.near[:2], (stacked, rows), ((width, 3 * height), (5, len(views))),
                                   strict=True):
            if old is None or old.size != size:
                if old is not None:
                    old.release()
                old = self.ctx.texture(size, 4, dtype="f4")
                old.filter = (moderngl.NEAREST, moderngl.NEAREST)
            old.write(data.tobytes())
            textures.append(old)
        self.near = (*textures, len(views))

    def _own_sky(self, context, transparent_opaque: bool) -> SkyMaps:
        """The pass's own sky maps (sky_visibility.own_sky_maps), drawn again only when the
        scene's buffers change."""
        gpu = context.scene
        key = (id(gpu), gpu.generation, transparent_opaque)
        if self.own[0] != key:
            self.own = (key, own_sky_maps(context, self.layers, transparent_opaque))
        return self.own[1]

    def _surfels(self, gpu, settings, transparent_opaque: bool) -> Patches:
        """The scene's surfels, sampled again only when its buffers change."""
        key = (id(gpu), gpu.generation, settings.surfels, transparent_opaque)
        if self.surfels[0] != key:
            self.surfels = (key, sample_surfels(gpu.scene, settings.surfels, transparent_opaque))
        return self.surfels[1]

    def invalidate(self) -> None:
        """Make the next ``prepare`` render the maps even for the same frame (benchmarks)."""
        self.key = None
        self.lit, self.own = (None, None), (None, None)

    def _targets(self, width: int, height: int) -> tuple:
        if self.atlas[0] != (width, height):
            for obj in self.atlas[1] or ():
                obj.release()
            textures = [self.ctx.texture((width, height), 4, dtype="f4") for _ in range(3)]
            depth = self.ctx.depth_renderbuffer((width, height))
            fbo = self.ctx.framebuffer(textures, depth_attachment=depth)
            self.atlas = ((width, height), (*textures, depth, fbo))
        return self.atlas[1]

    def _render(self, context, views: list[RsmView], transparent_opaque: bool) -> tuple:
        """Draw each view into its tile; the atlas' texels as (N, 4) float arrays."""
        from usdrender.gpu.conventions import CLEAR_DEPTH, DEPTH_FUNC

        side = max(v.size for v in views)
        columns = min(len(views), ATLAS_COLUMNS)
        rows = -(-len(views) // columns)
        *textures, _depth, fbo = self._targets(columns * side, rows * side)
        gpu = context.scene
        commands, spans = self.layers._view_commands(gpu, views, transparent_opaque)
        program = context.program("geometry.vert", "rsm.frag")
        vao = gpu.vertex_array(program)
        gpu.light_textures.bind(program, "spec")  # light_shaping's IES profiles
        ctx = self.ctx
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=CLEAR_DEPTH)
        gpu.bind_storage()
        ctx.enable_only(ctx.DEPTH_TEST)
        ctx.depth_func = DEPTH_FUNC
        for k, (view, (first, count)) in enumerate(zip(views, spans, strict=True)):
            x, y = (k % columns) * side, (k // columns) * side
            ctx.viewport = (x, y, view.size, view.size)
            matrix = np.ascontiguousarray(view.view_projection.T, np.float32).tobytes()
            program.uniforms(u_view_projection=matrix,
                             u_light_row=view.light_row, u_intensity=view.intensity,
                             u_ortho=view.ortho, u_texel_area=float(view.texel_area),
                             u_axis=view.axis)
            if count:
                vao.render_indirect(commands, mode=moderngl.TRIANGLES, count=count, first=first)
        ctx.disable(ctx.DEPTH_TEST)
        ctx.viewport = (0, 0, *context.size)
        vao.release()
        return tuple(np.frombuffer(t.read(), np.float32).reshape(-1, 4) for t in textures)

    def bind(self, program: Program) -> None:
        """The VPLs, for a program including common/indirect.glsl with INDIRECT 1."""
        program.set("u_vpl_count", int(self.count) if self.enabled else 0)
        self.buffer.bind_to_uniform_block(BUFFER_BINDINGS["Vpls"])
        texels, views, count = self.near
        program.set("u_vpl_view_count", count if self.enabled else 0)
        program.textures(u_vpl_texels=texels, u_vpl_views=views, u_vpl_brdf=self.brdf)

    def gl_objects(self) -> list:
        return [*self.layers.gl_objects(), self.buffer, self.brdf, *(self.atlas[1] or ()),
                *(t for t in self.near[:2] if t is not None)]

    def release(self) -> None:
        self.layers.release()
        self.buffer.release()
        self.brdf.release()
        for obj in [*(self.atlas[1] or ()), *(t for t in self.near[:2] if t is not None)]:
            obj.release()
