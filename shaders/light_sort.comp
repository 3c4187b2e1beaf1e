#version 430
// Sorts each listed cell's light indices in place, ascending. light_cull.comp fills a cell's
// list through atomics, in whatever order its invocations ran; the shading pass adds the
// lights in list order, and float addition is not associative, so unsorted lists make a
// render with many lights per cell differ in its last bits from run to run.
// LONG 0: one invocation per cell, an insertion sort (the host sends lists of at most
// SHORT_LIST lights). LONG 1: one work group per cell, a bitonic sort over the next power of
// two, in the form whose every exchange puts the smaller value at the lower index, so the
// padding past the list's end is never read or written: it stands for +infinity.
#include "common/light_grid.glsl"

layout(local_size_x = 64) in;
layout(std430, binding = BINDING_SORT_CELLS) buffer SortCells { uint sort_cells[]; };
uniform uint u_first;  // index in sort_cells of this dispatch's first cell
uniform uint u_cells;  // cells this dispatch sorts

void exchange(uint base, uint i, uint j, uint count) {
    if (j >= count) return;  // j holds +infinity: already in order
    uint a = cell_lights[base + i], b = cell_lights[base + j];
    if (a > b) {
        cell_lights[base + i] = b;
        cell_lights[base + j] = a;
    }
}

void main() {
#if LONG
    uint k = gl_WorkGroupID.x;
#else
    uint k = gl_GlobalInvocationID.x;
#endif
    if (k >= u_cells) return;
    CellRange range = cell_ranges[sort_cells[u_first + k]];
    uint base = range.offset, count = range.count;
#if LONG
    uint size = 1u;
    while (size < count) size <<= 1;
    uint pairs = size >> 1;
    for (uint block = 2u; block <= size; block <<= 1) {
        uint half_block = block >> 1;
        // the first step of a stage compares each element with its mirror in the block
        for (uint q = gl_LocalInvocationID.x; q < pairs; q += gl_WorkGroupSize.x) {
            uint start = (q / half_block) * block, offset = q % half_block;
            exchange(base, start + offset, start + block - 1u - offset, count);
        }
        memoryBarrierBuffer();
        barrier();
        for (uint d = half_block >> 1; d > 0u; d >>= 1) {
            for (uint q = gl_LocalInvocationID.x; q < pairs; q += gl_WorkGroupSize.x) {
                uint i = (q / d) * (d << 1) + q % d;
                exchange(base, i, i + d, count);
            }
            memoryBarrierBuffer();
            barrier();
        }
    }
#else
    for (uint i = 1u; i < count; ++i) {
        uint light = cell_lights[base + i];
        uint j = i;
        for (; j > 0u && cell_lights[base + j - 1u] > light; --j)
            cell_lights[base + j] = cell_lights[base + j - 1u];
        cell_lights[base + j] = light;
    }
#endif
}
