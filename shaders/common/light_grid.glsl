// Light lists per cell for tiled and clustered shading. A cell is a TILE_SIZE x TILE_SIZE
// pixel tile times one of SLICES exponential view-depth slices (SLICES = 1: tiled shading,
// one slice bounded by the tile's depth range). Built by light_cull.comp, read by
// lighting_lists.frag; binding points come from usdrender/gpu/binder.py BUFFER_BINDINGS.
// Per tile: view-depth range of its covered pixels and which of 32 equal bins of that range
// hold any (Harada's 2.5D culling: a light between two surfaces of a tile misses it).
#ifndef TILE_SIZE
#define TILE_SIZE 16
#endif
#ifndef SLICES
#define SLICES 1
#endif
struct TileDepth { vec2 range; uint mask; uint pad; };
layout(std430, binding = BINDING_TILE_DEPTHS) buffer TileDepths { TileDepth tile_depth[]; };
const float DEPTH_MARGIN = 1e-4;  // relative: depths rebuilt in other passes round differently
const float FRONT_MARGIN = 1e-4;  // relative: the same for the side of a one-sided light's plane

// Bin (0..31) of depth z in a tile's range.
int depth_bin(float z, vec2 range) {
    return int(clamp((z - range.x) / max(range.y - range.x, 1e-30) * 32.0, 0.0, 31.0));
}
struct CellRange { uint offset; uint count; };
layout(std430, binding = BINDING_CELL_RANGES) buffer CellRanges { CellRange cell_ranges[]; };
layout(std430, binding = BINDING_CELL_LIGHTS) buffer CellLights { uint cell_lights[]; };

// Tiled mode refines each tile's list per block of BLOCK_SIZE x BLOCK_SIZE pixels, the stamp
// llvmpipe's fragment function shades in one call: a block keeps the lights of its tile's
// list whose sphere meets the view-space box of its pixels and, unless FACING is 0, that lie
// in front of the tangent plane of one of its pixels (light_refine.comp). Block lists are
// packed one after another from a counter (passes/light_grid.py sizes the buffer).
const int BLOCK_SIZE = 4;
layout(std430, binding = BINDING_BLOCK_TOTAL) buffer BlockTotal { uint block_total; };
layout(std430, binding = BINDING_BLOCK_RANGES) buffer BlockRanges { CellRange block_ranges[]; };
layout(std430, binding = BINDING_BLOCK_LIGHTS) buffer BlockLights { uint block_lights[]; };


uniform ivec2 u_tiles;            // tiles across, down
uniform ivec2 u_blocks;           // blocks across, down (tiled refinement)
uniform vec2 u_slicing;           // near depth of slice 1, slices per e-fold of depth
#include "common/camera.glsl"

int slice_of(float depth) {
#if SLICES == 1
    return 0;
#else
    // slice 0 runs from the camera to u_slicing.x, then slices grow exponentially
    float s = 1.0 + floor(log(max(depth, 1e-30) / u_slicing.x) * u_slicing.y);
    return int(clamp(s, 0.0, float(SLICES - 1)));
#endif
}

// Depth range of slice s (the first starts at 0 and the last never ends), widened a little
// so that rounding in slice_of() never puts a pixel outside its slice's range.
vec2 slice_bounds(int s) {
    float lo = s == 0 ? 0.0 : u_slicing.x * exp(float(s - 1) / u_slicing.y);
    float hi = s == SLICES - 1 ? 3.4e38 : u_slicing.x * exp(float(s) / u_slicing.y);
    return vec2(lo * (1.0 - 1e-4), hi * (1.0 + 1e-4));
}

int cell_index(ivec2 tile, int slice) {
    return (slice * u_tiles.y + tile.y) * u_tiles.x + tile.x;
}

// View depth (distance along the view axis) of a reversed-Z window depth, for perspective
// and orthographic projections alike.
float view_depth(float raw) {
    mat4 P = u_projection;
    return -(P[3][2] - raw * P[3][3]) / (raw * P[2][3] - P[2][2]);
}

// View-space x (or y) at NDC coordinate n and view depth D: affine in D for a fixed n.
float view_xy(int axis, float n, float D) {
    mat4 P = u_projection;
    float w = P[3][3] - P[2][3] * D;  // w of the point at z = -D
    return (n * w + P[2][axis] * D - P[3][axis]) / P[axis][axis];
}

// View-space box around the frustum piece over the NDC rectangle lo..hi between view depths
// z0 and z1.
void view_box(vec2 lo, vec2 hi, float z0, float z1, out vec3 bmin, out vec3 bmax) {
    bmin = vec3(min(min(view_xy(0, lo.x, z0), view_xy(0, lo.x, z1)),
                    min(view_xy(0, hi.x, z0), view_xy(0, hi.x, z1))),
                min(min(view_xy(1, lo.y, z0), view_xy(1, lo.y, z1)),
                    min(view_xy(1, hi.y, z0), view_xy(1, hi.y, z1))),
                -z1);
    bmax = vec3(max(max(view_xy(0, lo.x, z0), view_xy(0, lo.x, z1)),
                    max(view_xy(0, hi.x, z0), view_xy(0, hi.x, z1))),
                max(max(view_xy(1, lo.y, z0), view_xy(1, lo.y, z1)),
                    max(view_xy(1, hi.y, z0), view_xy(1, hi.y, z1))),
                -z0);
}

// Index of the block holding pixel px (REFINED lists).
int block_index(ivec2 px) {
    ivec2 b = px / BLOCK_SIZE;
    return b.y * u_blocks.x + b.x;
}
