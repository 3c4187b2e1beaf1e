"""The dome's visibility on the GPU (docs/lights.md, DomeLight "Occlusion"): orthographic depth
maps of the scene seen from a fixed set of directions over the sky, importance-sampled from the
dome's luminance (usdrender.scene.dome_directions), which the shading passes read through
shaders/common/dome_visibility.glsl.

One object per dome_visibility pass, kept by the session. ``prepare`` re-renders the maps only
when the scene's buffers, the domes' maps or orientation, the settings, or the box of what the
camera sees change (that box moves in coarse steps, and is the scene's whole box when the
camera sees all of it): a camera moving over a still scene renders them once or a few times."""

from __future__ import annotations

import math
import time

import moderngl
import numpy as np

from usdrender.gpu.binder import BUFFER_BINDINGS, Program
from usdrender.gpu.depth_layers import ColourTargets, DepthLayers
from usdrender.gpu.dome_casters import casting, outline
from usdrender.gpu.shadow_plan import flat_boxes, receiver_box, solid_reach, visibility_map
from usdrender.scene.dome_directions import (
    REC709_LUMA,
    direction_colours,
    direction_solid_angles,
    dome_directions,
)

DIRECTION_FLOATS = 28  # shaders/common/dome_maps.glsl DomeDirection: seven vec4
MAX_DIRECTIONS = 256  # DomeOcclusionSettings.directions' bound
MAX_CASCADES = 2  # the uniform block holds MAX_CASCADES * MAX_DIRECTIONS records
AUTO_SIZES = (64, 256)  # texels: the bounds of ``size: auto``
RADIANCE_BOUNCES = 2  # the occluders' radiance is drawn twice: what they see of the sky, then of each other
# the radiance layers' texels per side: a quarter of the depth maps', at least 32 (each texel
# sums the sky over the directions: 256² layers cost 16 s a frame on llvmpipe at 960 x 540,
# lit as their faces were drawn)
RADIANCE_SCALE, RADIANCE_MIN = 4, 32
RADIANCE_GROUP = 8  # local_size_x and _y of shaders/dome_radiance.comp


def radiance_size(size: int) -> int:
    """Texels per side of the occluders' radiance layers for depth maps of ``size``."""
    return min(size, max(RADIANCE_MIN, size // RADIANCE_SCALE))


def map_size(size: int | str, width: int, height: int) -> int:
    """Texels per side of each direction's map for a ``width`` x ``height`` image: ``size``, or
    for ``auto`` a quarter of the image's longer side rounded up to a multiple of 32, within
    AUTO_SIZES (below 64 a sphere's contact shadow is a texel or two wide; 256 is as much as a
    1080p frame's half-resolution resolve tells apart). A 64-pixel test render then fills 32
    maps of 64² rather than 256²."""
    if size != "auto":
        return int(size)
    quarter = -(-max(width, height) // 4)
    return min(AUTO_SIZES[1], max(AUTO_SIZES[0], -(-quarter // 32) * 32))


def lobe_limit(count: int) -> float:
    """The sharpest reflection kernel exp(κ (cos θ − 1)) the directions resolve: about as wide
    as their spacing, √(4π / count) radians (κ = 2 / spacing²)."""
    return count / (2.0 * math.pi)


def cone_tan(count: int) -> float:
    """tan of the half-angle of the cone each of ``count`` directions stands for: the cone of
    solid angle 4 pi / count, 2 pi (1 - cos a) = 4 pi / count (the softening's radius per unit
    of blocker height, common/dome_visibility.glsl)."""
    cos_a = max(1.0 - 2.0 / count, -1.0 + 1e-6)
    return math.tan(min(math.acos(cos_a), 0.45 * math.pi))


def pack_directions(views: list, directions: np.ndarray, weights: np.ndarray,
                    colours: np.ndarray, outlines: list, shares: np.ndarray) -> np.ndarray:
    """The DomeDirection rows: the orthographic view-projection's x, y and depth rows (clip w
    is 1), the direction toward the sky and its weight, the texel's world size, the window
    depth per world unit along the light, the sky's red and blue over its luminance there
    (dome_directions.direction_colours), the outline of the casters drawn in the map
    (dome_casters.outline), and its share of the sphere in the weights' units
    (dome_directions.direction_solid_angles: what the occluders' radiance is summed with)."""
    rows = np.zeros((max(len(views), 1), DIRECTION_FLOATS), dtype=np.float32)
    for row, view, d, w, c, o, y in zip(rows, views, directions, weights, colours, outlines,
                                        shares, strict=True):
        row[0:12] = view.view_projection[:3].reshape(12)
        row[12:15], row[15] = d, w
        row[16], row[17] = view.texel, 1.0 / view.depth_range
        row[18:20] = c
        row[20:24] = o
        row[24] = y
    return rows


def _span(box) -> float:
    return float(np.max(np.asarray(box[1]) - np.asarray(box[0])))


class DomeVisibility:
    def __init__(self, ctx: moderngl.Context, programs=None):
        """``programs``: unused (a Resource's maker receives the session's cache)."""
        self.ctx = ctx
        self.layers = DepthLayers(ctx)
        self.maps = self.layers.array("dome", 1, 1)
        # the occluders' radiance per texel (``bounce``), else a 1-texel stand-in
        self.radiance = self.layers.colour_array("dome_radiance", 1, 1)
        self.bounce = False
        # the domes' bounces a shading pass takes from the radiance: 1 from what the occluders
        # see of the sky, 2 from what they see of each other (the indirect light's surfels
        # carry the later ones)
        self.bounces = 0
        self.buffer = ctx.buffer(reserve=MAX_CASCADES * MAX_DIRECTIONS * DIRECTION_FLOATS * 4)
        self.key = None
        self.count = 0  # directions of the last maps (0: no dome, nothing to occlude)
        self.cascades = 1  # 2: a near set of maps, then the far one (records and layers)
        self.enabled = True  # bench frame turns the occlusion off to time it
        self.directions = np.zeros((0, 3))  # world space, toward the sky
        self.weights = np.zeros(0)
        self.ms = 0.0  # time of the last rendering of the maps
        self.renders = 0  # times the maps were rendered (bench dome checks a still frame keeps them)
        self.stats: dict = {"directions": 0}
        # (key, (directions, weights, colours) in the dome's frame)
        self._sampled: tuple = (None, None)
        self.views: list = []  # the last maps' views, cascade by cascade (near first)
        self._sky: tuple = (None, None)  # (renders, SkyMaps): the maps read back for the domes' bounce

    def prepare(self, context, dome, count: int, size: int | str, transparent_opaque: bool,
                bounce: bool = False) -> bool:
        """Render the maps for this frame unless they were made for the same view, scene and
        dome; ``dome``: the frame's DomeLighting; ``bounce``: the maps carry their occluders'
        radiance too (shaders/dome_faces.frag, shaders/dome_radiance.comp). True when they were
        rendered."""
        if not dome.active:
            self.count, self.key = 0, None
            self.stats = {"directions": 0}
            return False
        size = map_size(size, context.width, context.height)
        gpu = context.scene
        bounds = gpu.scene.bounds
        receivers = receiver_box(context.camera, bounds)
        # under a sky over a wide floor the maps over what the camera sees span the horizon
        # (1.4 m texels at 64² on an 80 m floor): a near cascade covers what the solid casters
        # shade, unless that is no smaller than half of it
        reach = solid_reach(self.layers.caster_boxes(gpu, transparent_opaque))
        near = receivers if reach is None else receiver_box(context.camera, bounds, reach)
        boxes = [near, receivers] if _span(near) <= 0.5 * _span(receivers) else [receivers]
        # the receivers' boxes move in coarse steps: a camera moving within them keeps the maps
        key = (np.asarray(boxes).tobytes(), id(gpu), gpu.generation, dome.builds,
               dome.world_to_env.tobytes(), count, size, transparent_opaque, bounce,
               (dome.diffuse_scale / max(dome.specular_scale, 1e-30)) if bounce else None)
        if key == self.key:
            return False
        start = time.perf_counter()
        if self._sampled[0] != (dome.builds, count):
            local, weights = dome_directions(count, dome.luminance)
            self._sampled = ((dome.builds, count), (local, weights, direction_colours(dome.radiance, local),
                                                    direction_solid_angles(count, dome.luminance,
                                                                           dome.mean_radiance @ REC709_LUMA)))
        local, weights, colours, shares = self._sampled[1]
        # env = world_to_env @ world: row vectors go back to world by the same matrix
        directions = local @ dome.world_to_env
        views = [visibility_map(d, box, bounds, size) for box in boxes for d in directions]
        self.maps = self.layers.array("dome", size, len(views))
        casters = self.layers.caster_boxes(gpu, transparent_opaque)
        # behind a near cascade the far one is read only beyond the solid casters' reach, where
        # they hide little sky (solid_reach): it draws the flat casters alone
        far_keep = flat_boxes(casters) if len(boxes) > 1 else np.ones(len(casters), bool)
        keep = [None] * count * (len(boxes) - 1) + [far_keep] * count
        # per direction the outline of what can hide the sky from some point of the scene (its
        # box: the indirect light's surfels read the maps off screen too); the maps still draw
        # the rest, as a mirror's reflection ray marched through them must meet a floor
        drawn = [far_keep if c == len(boxes) - 1 else np.ones(len(casters), bool) for c in range(len(boxes))]
        outlines = [outline(casters[casting(casters, d, bounds) & drawn[k // count]], v.view_projection)
                    for k, (d, v) in enumerate(zip(np.tile(directions, (len(boxes), 1)), views, strict=True))]
        data = pack_directions(views, np.tile(directions, (len(boxes), 1)), np.tile(weights, len(boxes)),
                               np.tile(colours, (len(boxes), 1)), outlines,
                               np.tile(shares, len(boxes))).tobytes()
        self.buffer.write(data)  # a uniform block's size: as many directions as it can hold
        self.layers.render(context, [(v, self.maps, i) for i, v in enumerate(views)],
                           transparent_opaque, keep)
        self.count, self.cascades, self.bounce = count, len(boxes), bounce
        self.bounces = RADIANCE_BOUNCES if bounce else 0
        if bounce:
            self._render_radiance(context, dome, views, np.tile(directions, (len(boxes), 1)),
                                  transparent_opaque, keep)
        self.ctx.finish()
        self.key = key
        self.renders += 1
        self.directions, self.weights, self.views = directions, weights, views
        self.ms = (time.perf_counter() - start) * 1000.0
        self.stats = {"directions": count, "size": size, "cascades": len(boxes),
                      "texel": [views[i * count].texel for i in range(len(boxes))],
                      "caster_instances": self.layers.draws[0], "ms": round(self.ms, 3)}
        return True

    def _render_radiance(self, context, dome, views: list, directions: np.ndarray,
                         transparent_opaque: bool, keep: list) -> None:
        """The occluders' radiance layers, after every depth layer exists (a caster is lit by
        what it sees of the sky in them): the faces turned away from each direction drawn into
        layers of albedo, normal and position, then lit per texel by a compute pass, twice (by
        the sky they see, then also by what the first lighting says hides the rest: a sphere's
        underside over a floor shines with the floor's light onto the floor)."""
        size = radiance_size(views[0].size)
        count = len(views)
        faces = [self.layers.colour_array(name, size, count, dtype) for name, dtype in
                 (("dome_face_albedo", "f2"), ("dome_face_normal", "f2"), ("dome_face_position", "f4"))]
        draw = context.program("dome_faces.vert", "dome_faces.frag")

        def each(k: int) -> None:
            draw.set("u_map_direction", tuple(float(c) for c in directions[k]))

        self.layers.render(context, [(v, i) for i, v in enumerate(views)], transparent_opaque, keep,
                           ColourTargets(draw, faces, each))
        light = context.compute("dome_radiance.comp", {"DOME_OCCLUSION": 1})
        dome.bind(light)
        self._bind_maps(light)
        light.textures(u_face_albedo=faces[0], u_face_normal=faces[1], u_face_position=faces[2])
        first = self.layers.colour_array("dome_radiance_first", size, count)
        last = self.layers.colour_array("dome_radiance", size, count)
        groups = -(-size // RADIANCE_GROUP)
        for target, bounce in ((first, False), (last, True)):
            light.set("u_dome_bounce", bounce)
            light.texture("u_dome_radiance_maps", last if target is first else first)
            light.image("u_radiance", target, read=False, write=True)
            light.run(groups, groups, count)
            self.ctx.memory_barrier()
        self.radiance = last
        # a sharp reflection reads it between texels (common/dome_maps.glsl)
        last.filter = (moderngl.LINEAR, moderngl.LINEAR)

    def sky_maps(self):
        """The maps as SkyMaps (gpu/sky_visibility.py), read back once per rendering; None
        while there are none (no emitting dome)."""
        if self.count == 0:
            return None
        if self._sky[0] != self.renders:
            from usdrender.gpu.depth import read_depth_array
            from usdrender.gpu.sky_visibility import SkyMaps

            n = self.count
            cascades = tuple(tuple(self.views[c * n:(c + 1) * n]) for c in range(self.cascades))
            self._sky = (self.renders, SkyMaps(self.directions, self.weights, cascades,
                                               read_depth_array(self.maps)))
        return self._sky[1]

    def invalidate(self) -> None:
        """Make the next ``prepare`` render the maps even for the same frame (benchmarks)."""
        self.key = None

    def bind(self, program: Program) -> None:
        """The maps and their records, for a program including common/dome_visibility.glsl
        with DOME_OCCLUSION 1 or 2, and the occluders' radiance where the maps carry it."""
        self._bind_maps(program)
        program.set("u_dome_bounce", bool(self.bounce))
        program.texture("u_dome_radiance_maps", self.radiance)

    def _bind_maps(self, program: Program) -> None:
        program.set("u_dome_occlusion", bool(self.enabled and self.count > 0))
        program.set("u_dome_direction_count", int(self.count))
        program.set("u_dome_cascades", int(self.cascades))
        program.set("u_dome_lobe_limit", lobe_limit(max(self.count, 1)))
        program.set("u_dome_cone_tan", cone_tan(max(self.count, 1)))
        program.texture("u_dome_visibility_maps", self.maps)
        self.buffer.bind_to_uniform_block(BUFFER_BINDINGS["DomeDirections"])

    def gl_objects(self) -> list:
        """What it holds across frames."""
        return [*self.layers.gl_objects(), self.buffer]

    def release(self) -> None:
        self.layers.release()
        self.buffer.release()
