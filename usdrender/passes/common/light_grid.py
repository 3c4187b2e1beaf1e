"""Per-cell light lists built on the GPU for tiled and clustered shading.

Cells are screen tiles times exponential view-depth slices (one slice: tiled). The depth range
of each tile (tile_depth.comp), then per light (light_cull.comp, one invocation each) the cells
it meets. The first frame counts per cell, takes an exclusive prefix sum of the counts in
numpy (sizing the list buffer exactly) and writes the lists; later frames write straight into
per-cell slots as long as the previous frame's longest list, with room to spare, and redo the
frame the exact way when a slot overflows (the counts read back are exact either way).
Tiled shading then refines each tile's list per 4 x 4 pixel block (light_refine.comp), by
the block's box and, for UsdPreviewSurface, by its pixels' tangent planes: shading on llvmpipe
costs what the lists hold, so tighter lists are the speed (docs/many-lights.md).
"""

from __future__ import annotations

import math

import moderngl
import numpy as np

from usdrender.errors import InputError
from usdrender.gpu.binder import BUFFER_BINDINGS, Program
from usdrender.gpu.conventions import gl_matrix

BLOCK = 4  # BLOCK_SIZE: side of a refined block in pixels
# Block lists pay for reading every pixel once more where tile lists average this many lights
# or more (measured break-even on the light field at 1080p: about 3.5; docs/many-lights.md).
REFINE_MIN_LIGHTS_PER_TILE = 4.0
MAX_STORAGE_BYTES = 128 * 2**20  # GL_MAX_SHADER_STORAGE_BLOCK_SIZE on llvmpipe
CULL_GROUP = 64  # local_size_x of light_cull.comp, and of light_sort.comp
# Lists up to this long are sorted one per invocation (insertion: the culling fills them nearly
# in order, and llvmpipe's barriers make a work group's bitonic sort the slower below this),
# longer ones by a work group (bitonic: bounded for any order)
SHORT_LIST = 256
MAX_GROUPS = 65535  # GL_MAX_COMPUTE_WORK_GROUP_COUNT's least guaranteed x


def slicing(context, slices: int) -> tuple[float, float]:
    """(depth where slice 1 starts, slices per e-fold of depth): slices 1..S-1 cover the view
    depths of the scene's bounding box exponentially; slice 0 holds everything nearer."""
    lo, hi = context.scene.scene.bounds
    corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    depth = -(corners @ context.camera.view.T)[:, 2]
    near = max(context.camera.near, float(depth.min()), 1e-6)
    far = max(float(depth.max()), near * 1.001)
    return near, max(slices - 1, 1) / math.log(far / near)


class LightGrid:
    def __init__(self, context, tile_size: int, slices: int, facing: bool = True):
        """``facing``: block lists may drop lights behind every pixel of a block, right for
        shading whose every term carries n.l (not blinn_phong's specular, which lacks it)."""
        ctx, size = context.ctx, context.size
        self.ctx = ctx
        self.tile_size, self.slices = tile_size, slices
        self.tiles = (math.ceil(size[0] / tile_size), math.ceil(size[1] / tile_size))
        self.blocks = (math.ceil(size[0] / BLOCK), math.ceil(size[1] / BLOCK))
        self.cells = self.tiles[0] * self.tiles[1] * slices
        self.defines = {"TILE_SIZE": tile_size, "SLICES": slices, "FACING": int(facing)}
        self.depth_program = context.compute("tile_depth.comp", self.defines)
        self.count_program = context.compute("light_cull.comp", {**self.defines, "COUNT_PASS": 1})
        self.fill_program = context.compute("light_cull.comp", {**self.defines, "COUNT_PASS": 0})
        self.tile_depth = ctx.buffer(reserve=self.tiles[0] * self.tiles[1] * 16)
        self.ranges = ctx.buffer(reserve=self.cells * 8)
        self.lists = ctx.buffer(reserve=4096)
        self.pairs = 0
        # tiled shading refines each tile's list per block (light_refine.comp); blocks must not
        # straddle tiles
        refines = slices == 1 and tile_size % BLOCK == 0
        self.refine_program = context.compute("light_refine.comp", self.defines) if refines else None
        self.block_total = ctx.buffer(reserve=4)
        self.block_ranges = ctx.buffer(reserve=self.blocks[0] * self.blocks[1] * 8)
        self.block_lists = ctx.buffer(reserve=4096)
        self.block_capacity = 0  # entries the next refinement reserves; 0: not sized yet
        self.kept = 0.0  # the last refinement's entries over their bound; 0: none yet
        self.refined = False
        self.capacity = 0  # lights a cell's slot holds in one-pass culling; 0: not sized yet
        self.sort_cells = ctx.buffer(reserve=4096)
        self.sort_programs: dict[int, Program] = {}  # by LONG, compiled when first needed
        self._slots: tuple[int, bytes] = (0, b"")

    def set_uniforms(self, prog: Program, context) -> None:
        prog.uniforms(u_tiles=self.tiles, u_blocks=self.blocks, u_slicing=slicing(context, self.slices),
                      u_view=gl_matrix(context.camera.view),
                      u_projection=gl_matrix(context.camera.projection))

    def bind(self) -> None:
        for block, buffer in (("TileDepths", self.tile_depth), ("CellRanges", self.ranges),
                              ("CellLights", self.lists), ("BlockTotal", self.block_total),
                              ("BlockRanges", self.block_ranges), ("BlockLights", self.block_lists)):
            buffer.bind_to_storage_buffer(BUFFER_BINDINGS[block])

    def build(self, context, cutoff: float) -> None:
        ctx, scene = self.ctx, context.scene
        scene.bind_storage()
        self.bind()
        lights = dict(u_light_count=scene.light_count, u_distant_count=scene.distant_count,
                      u_light_cutoff=cutoff, u_size=(float(context.width), float(context.height)))
        self.set_uniforms(self.depth_program, context)
        self.depth_program.texture("u_depth", context.input("depth"))
        for prog in (self.count_program, self.fill_program):
            self.set_uniforms(prog, context)
            prog.uniforms(u_near=float(context.camera.near), **lights)
        if self.refine_program is not None:
            self.set_uniforms(self.refine_program, context)
            self.refine_program.textures(u_depth=context.input("depth"),
                                         u_normal_material=context.input("normal_material"))
            self.refine_program.uniforms(**lights)
        self.depth_program.run(math.ceil(self.tiles[0] / 8), math.ceil(self.tiles[1] / 8))
        ctx.memory_barrier()
        groups = math.ceil((scene.light_count - scene.distant_count) / CULL_GROUP)
        slots = self.cells * self.capacity
        if self.capacity and 4 * slots <= MAX_STORAGE_BYTES:
            # One culling pass into slots of `capacity` lights a cell, the previous frame's
            # longest list with room to spare; its counts are exact even where a slot
            # overflows, and then serve the two-pass path below.
            self.lists = self._grown(self.lists, 4 * slots)
            self.ranges.write(self._slot_ranges())
            self.bind()
            self.fill_program.set("u_capacity", self.capacity)
            if groups:
                self.fill_program.run(groups)
                ctx.memory_barrier()
            counts = np.frombuffer(self.ranges.read(), dtype=np.uint32)[1::2]
            fits = int(counts.max(initial=0)) <= self.capacity
        else:
            self.ranges.clear()
            if groups:
                self.count_program.run(groups)
                ctx.memory_barrier()
            counts = np.frombuffer(self.ranges.read(), dtype=np.uint32)[1::2]
            fits = False
        self.pairs = int(counts.sum(dtype=np.uint64))
        if not fits:
            # exact lists from the counts (the prefix sum sizes the buffer), then room for
            # the next frames' lists
            self._reserve(self.pairs)
            offsets = np.concatenate([[0], np.cumsum(counts, dtype=np.uint64)[:-1]]).astype(np.uint32)
            self.ranges.write(np.stack([offsets, np.zeros_like(offsets)], axis=1).tobytes())
            self.bind()  # the list buffer may have grown
            self.fill_program.set("u_capacity", 0)
            if groups:
                self.fill_program.run(groups)
                ctx.memory_barrier()
            self.capacity = 1 << int(counts.max(initial=0) * 5 // 4).bit_length()
        self._sort(context, counts)
        self.refined = self.refine_program is not None and self._refine(context)

    def _sort(self, context, counts: np.ndarray) -> None:
        """Each list of two lights or more in ascending light order (light_sort.comp): the
        culling's atomics fill a list in any order, and the shading adds the lights in list
        order, so without this a render with many lights per cell is not reproducible to the
        bit. Only the cells that need it are dispatched, short lists one per invocation."""
        cells = np.flatnonzero(counts >= 2)
        if not cells.size:
            return
        short = counts[cells] <= SHORT_LIST
        order = np.concatenate([cells[short], cells[~short]]).astype(np.uint32)
        self.sort_cells = self._grown(self.sort_cells, order.nbytes)
        self.sort_cells.write(order.tobytes())
        self.sort_cells.bind_to_storage_buffer(BUFFER_BINDINGS["SortCells"])
        n_short = int(short.sum())
        for long, first, total, per_group in ((0, 0, n_short, CULL_GROUP),
                                              (1, n_short, order.size - n_short, 1)):
            if not total:
                continue
            prog = self.sort_programs.get(long)
            if prog is None:
                prog = self.sort_programs[long] = context.compute(
                    "light_sort.comp", {**self.defines, "LONG": long})
            step = MAX_GROUPS * per_group
            for start in range(0, total, step):
                cells_now = min(step, total - start)
                prog.uniforms(u_first=first + start, u_cells=cells_now)
                prog.run(math.ceil(cells_now / per_group))
        self.ctx.memory_barrier()

    def _refine(self, context) -> bool:
        """Block lists from the tile lists; False where they would not fit a storage buffer
        (the shading pass then reads the tile lists)."""
        prog, limit = self.refine_program, MAX_STORAGE_BYTES // 4
        if self.pairs < REFINE_MIN_LIGHTS_PER_TILE * self.tiles[0] * self.tiles[1]:
            return False
        # each block's list is part of its tile's: at most blocks-per-tile times the pairs
        bound = max((self.tile_size // BLOCK) ** 2 * self.pairs, 1)
        if self.kept * bound > limit:
            return False  # the last frame's share of the bound would not fit: skip the dispatch
        reserve = min(self.block_capacity or bound // 2, bound, limit)
        inverse = np.linalg.inv(context.camera.view)
        prog.uniforms(u_inverse_view=gl_matrix(inverse),
                      u_view_scale=float(np.linalg.norm(inverse[:3, :3], 2)))
        for _ in range(2):
            self.block_lists = self._grown(self.block_lists, 4 * reserve)
            capacity = min(self.block_lists.size // 4, limit)
            self.block_total.write(bytes(4))
            self.bind()
            prog.set("u_block_capacity", capacity)
            prog.run(math.ceil(self.blocks[0] / 8), math.ceil(self.blocks[1] / 8))
            self.ctx.memory_barrier()
            total = int(np.frombuffer(self.block_total.read(), dtype=np.uint32)[0])
            self.kept = total / bound
            # room for the next frames' lists, as for the cells' slots
            self.block_capacity = 1 << int(total * 5 // 4).bit_length()
            if total <= capacity:
                return True
            if total > limit:
                return False
            reserve = total  # the counter reached the exact total: redo with room for it
        return False

    def _slot_ranges(self) -> bytes:
        """(offset, 0) per cell for slots of `capacity` lights, made once per capacity."""
        if self._slots[0] != self.capacity:
            offsets = np.arange(self.cells, dtype=np.uint32) * np.uint32(self.capacity)
            self._slots = (self.capacity, np.stack([offsets, np.zeros_like(offsets)], axis=1).tobytes())
        return self._slots[1]

    def shaded_entries(self) -> int:
        """How many (pixel-group list, light) entries the shading pass reads: the block lists'
        when refined (a read-back, for the benchmark's records), else the cells'."""
        if not self.refined:
            return self.pairs
        return int(np.frombuffer(self.block_total.read(), dtype=np.uint32)[0])

    def fill_every_cell(self, light_indices: np.ndarray) -> None:
        """Every cell lists the same lights (the benchmark's floor)."""
        self._reserve(light_indices.size)
        self.lists.write(light_indices.astype(np.uint32).tobytes())
        ranges = np.zeros((self.cells, 2), dtype=np.uint32)
        ranges[:, 1] = light_indices.size
        self.ranges.write(ranges.tobytes())
        self.pairs = light_indices.size * self.cells
        self.refined = False

    def _reserve(self, entries: int) -> None:
        need = max(entries, 1) * 4
        if need > MAX_STORAGE_BYTES:
            raise InputError(f"light lists need {need / 2**20:.0f} MiB, more than a storage "
                              f"buffer holds ({MAX_STORAGE_BYTES >> 20} MiB); raise "
                              "lighting.cutoff or lighting.tile_size")
        self.lists = self._grown(self.lists, need)

    def _grown(self, buffer: moderngl.Buffer, need: int) -> moderngl.Buffer:
        if buffer.size >= need:
            return buffer
        buffer.release()
        return self.ctx.buffer(reserve=1 << (need - 1).bit_length())

    def release(self) -> None:
        # the programs belong to the session's cache
        for b in (self.tile_depth, self.ranges, self.lists, self.block_total, self.block_ranges,
                  self.block_lists, self.sort_cells):
            b.release()
