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

import time
from dataclasses import dataclass

import moderngl
import numpy as np

from usdrender.gpu.binder import BUFFER_BINDINGS, Program
from usdrender.gpu.depth_layers import DepthLayers
from usdrender.gpu.shadow_plan import visibility_map
from usdrender.scene.dome_directions import fibonacci_sphere
from usdrender.scene.envmap import sh9_basis
from usdrender.scene.radiosity import Patches, later_bounces, sample_surfels
from usdrender.scene.types import DISTANT

MAX_VPLS = 1024  # shaders/common/indirect.glsl: three vec4 arrays of this length (48 KiB)
ATLAS_COLUMNS = 16
NESTED = 0.5  # a distant light's nested map over the camera's box, where it is this or less across
SKY_DIRECTIONS, SKY_MAP = 24, 32  # the domes' visibility at the surfels: orthographic maps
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


def sky_views(bounds) -> tuple[np.ndarray, list[RsmView]]:
    """The directions toward the sky (uniform over the sphere) and their orthographic views
    over the whole scene, for the domes' visibility at the surfels (no flux: positions only)."""
    directions = fibonacci_sphere(SKY_DIRECTIONS)
    views = []
    for d in directions:
        m = visibility_map(d, bounds, bounds, SKY_MAP)
        views.append(RsmView(0, (0.0, 0.0, 0.0), m.view_projection, SKY_MAP, True, m.texel ** 2,
                             (0.0, 0.0, 0.0)))
    return directions, views


def sky_irradiance(surfels: Patches, sh: np.ndarray, directions: np.ndarray, views: list[RsmView],
                   first: int, position: np.ndarray) -> np.ndarray:
    """(S, 3) the domes' irradiance at the surfels, the SH irradiance of their normals (``sh``:
    DomeLighting's, cosine and exposure in) times the cosine-weighted fraction of the sky
    directions over their hemisphere that they see: a surfel sees the sky along a direction
    where its view's texel (views[first + k] of the atlas ``position``) holds nothing, or a
    surface no higher toward the sky than the surfel, within a texel and its slope."""
    side = max(v.size for v in views)
    columns = min(len(views), ATLAS_COLUMNS)
    seen = np.zeros(len(surfels))
    weight = np.zeros(len(surfels))
    points = np.c_[surfels.position, np.ones(len(surfels))]
    for k, direction in enumerate(directions):
        view = views[first + k]
        cos = surfels.normal @ direction
        clip = points @ view.view_projection.T
        ij = np.clip(((clip[:, :2] / clip[:, 3:4] + 1.0) * 0.5 * view.size).astype(int), 0, view.size - 1)
        tile = first + k
        x0, y0 = (tile % columns) * side, (tile // columns) * side
        texel = position[(y0 + ij[:, 1]) * columns * side + x0 + ij[:, 0]]
        above = (texel[:, :3] - surfels.position) @ direction
        slope = np.minimum(np.sqrt(np.maximum(1.0 - cos**2, 0.0)) / np.maximum(cos, 1e-3), 3.0)
        visible = (texel[:, 3] <= 0.0) | (above < np.sqrt(view.texel_area) * (1.0 + slope))
        facing = np.maximum(cos, 0.0)
        seen += facing * visible
        weight += facing
    fraction = np.where(weight > 0.0, seen / np.maximum(weight, 1e-30), 0.0)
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
                sky: np.ndarray | None = None) -> np.ndarray:
    """The surfels as VPLs of bounces 2 .. ``bounces`` (a (3, n, 4) block; those that carry
    no flux are left out), lit by the first bounce's block ``first``, and of bounces 1 ..
    ``bounces`` of the domes' light, ``sky`` the irradiance they see of it (None: none)."""
    sources = Patches(first[0, :, :3].astype(np.float64), first[1, :, :3].astype(np.float64),
                      first[2, :, :3].astype(np.float64), first[0, :, 3].astype(np.float64))
    flux = later_bounces(surfels, sources, bounces, sky)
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
        self.ms = 0.0
        self.stats: dict = {"vpls": 0}

    def prepare(self, context, shadows, settings, transparent_opaque: bool, seen=None,
                dome=None) -> bool:
        """Render the maps unless they were made for the same scene, lights and settings
        (``settings``: the pass's IndirectSettings); ``shadows``: this frame's ShadowMaps (their
        plan names the lights and views); ``seen``: the box of what the camera sees, if known;
        ``dome``: the DomeLighting whose light bounces (``settings.dome``), else None. With
        ``settings.bounces`` above 1 or a dome, the surfels' solve follows the maps."""
        gpu = context.scene
        size = settings.size
        views = rsm_views(gpu.scene, shadows.plan, gpu.packed_light_index, size,
                          seen) if shadows else []
        # the sky views follow the scene's bounds (its generation): made only for new maps
        key = (id(gpu), gpu.generation, size, settings.bounces, settings.surfels, transparent_opaque,
               tuple((v.light_row, v.intensity, v.view_projection.tobytes(), v.size) for v in views),
               None if dome is None else dome.sh.tobytes())
        if key == self.key:
            return False
        start = time.perf_counter()
        directions, skies = sky_views(gpu.scene.bounds) if dome is not None else (None, [])
        every = views + skies
        texels = self._render(context, every, transparent_opaque) if every else None
        if texels is not None:
            tiles = atlas_tiles(every, len(texels[0]))
            position, normal, flux = leave_out_nested(every, *texels, tiles)
            flux[tiles >= len(views)] = 0.0  # the sky views': positions only
            texels = (position, normal, flux)
        solve = texels is not None and (settings.bounces > 1 or dome is not None)
        surfels = self._surfels(gpu, settings, transparent_opaque) if solve else None
        first_limit = MAX_VPLS - (len(surfels) if surfels is not None else 0)
        none = np.zeros((3, 0, 4))
        first = pack_vpls(*texels, first_limit)[0] if texels is not None else none
        later = none
        if surfels is not None:
            sky = None if dome is None else sky_irradiance(surfels, dome.sh, directions, every,
                                                           len(views), texels[0])
            later = surfel_vpls(surfels, first, settings.bounces, sky)
        data, count = block_bytes(first, later)
        self.vpls = tuple(np.concatenate([first, later], axis=1))
        self.buffer.write(data)
        self.key, self.count = key, count
        self.ms = (time.perf_counter() - start) * 1000.0
        self.stats = {"vpls": count, "surfel_vpls": later.shape[1], "views": len(views),
                      "sky_views": len(skies), "size": size, "bounces": settings.bounces,
                      "ms": round(self.ms, 3)}
        return True

    def _surfels(self, gpu, settings, transparent_opaque: bool) -> Patches:
        """The scene's surfels, sampled again only when its buffers change."""
        key = (id(gpu), gpu.generation, settings.surfels, transparent_opaque)
        if self.surfels[0] != key:
            self.surfels = (key, sample_surfels(gpu.scene, settings.surfels, transparent_opaque))
        return self.surfels[1]

    def invalidate(self) -> None:
        """Make the next ``prepare`` render the maps even for the same frame (benchmarks)."""
        self.key = None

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

    def gl_objects(self) -> list:
        return [*self.layers.gl_objects(), self.buffer, *(self.atlas[1] or ())]

    def release(self) -> None:
        self.layers.release()
        self.buffer.release()
        for obj in self.atlas[1] or ():
            obj.release()
