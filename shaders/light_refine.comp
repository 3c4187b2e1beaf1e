#version 430
// Tiled shading's second culling step, one invocation per block of BLOCK_SIZE x BLOCK_SIZE
// pixels: the block keeps the lights of its tile's list whose sphere meets the box around its
// pixels (their depth range over the block's rectangle) and, with FACING, that lie in front of
// the tangent plane of some pixel. A light behind every pixel of the block adds exactly 0
// there, its n.l being 0 (Olsson, Billeter & Assarsson 2012 cull by normal cones for the same
// reason). The block's list is packed at an offset taken from one counter; where the buffer
// would overflow, the block gets no list and the host redoes the dispatch with room for the
// total the counter reached (passes/light_grid.py).
#include "common/scene.glsl"
#include "common/light_range.glsl"
#include "common/light_grid.glsl"
#include "common/gbuffer.glsl"

layout(local_size_x = 8, local_size_y = 8) in;
#include "common/gbuffer_textures.glsl"
uniform mat4 u_inverse_view;
uniform float u_view_scale;  // largest stretch of u_inverse_view's 3 x 3: 1 for a rigid camera
uniform uint u_block_capacity;
const uint MASKED = 128u;
const float FACING_MARGIN = 1e-4;  // relative: the shading pass rebuilds positions a little differently

// The block's box (view space) and, in world space, a bound on its pixels' tangent planes: for
// every covered pixel (P, N) and any point X,
//   N.(X - P) = a.(X - c) + (N - a).(X - c) + N.(c - P) <= a.(X - c) + eps |X - c| + h
// with a the first covered pixel's normal, eps = max |N - a|, c the box's centre and h its
// half diagonal (|N| <= 1). N need not be unit length, only point the normal's way.
struct Block { vec3 lo; vec3 hi; vec3 c; vec3 a; float eps; float h; };

bool keeps(Light light, Block b) {
    vec3 x = (u_view * vec4(light.position_kind.xyz, 1.0)).xyz;
    vec3 d = max(max(b.lo - x, x - b.hi), 0.0);
    // a one-sided light's plane leaves the block's bounding sphere (world space) behind it
    float front = front_distance(light, b.c) + b.h;
    bool meets = dot(d, d) < light_bound2(light)
                 && front > -FRONT_MARGIN * length(light.position_kind.xyz - b.c);
#if FACING
    vec3 to = light.position_kind.xyz - b.c;
    float len = length(to);
    // an area light's shape reaches light.axis_u_extent.w past its centre (|N| <= 1)
    float extent = light.axis_u_extent.w;
    return meets && dot(b.a, to) + b.eps * len + b.h + extent > -FACING_MARGIN * len;
#else
    return meets;
#endif
}

void main() {
    ivec2 block = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(block, u_blocks))) return;
    ivec2 p0 = block * BLOCK_SIZE;
    int index = block.y * u_blocks.x + block.x;
    CellRange parent = cell_ranges[cell_index(p0 / TILE_SIZE, 0)];
    if (parent.count == 0u) {  // nothing to refine: skip reading the pixels
        block_ranges[index] = CellRange(0u, 0u);
        return;
    }
    ivec2 p1 = min(p0 + BLOCK_SIZE, textureSize(u_depth, 0));
    float nearest = 0.0, farthest = 2.0;  // reversed Z: larger is nearer
    Block b;
    b.a = vec3(0.0);
    b.eps = 0.0;
    for (int y = p0.y; y < p1.y; ++y) {
        for (int x = p0.x; x < p1.x; ++x) {
            float d = texelFetch(u_depth, ivec2(x, y), 0).r;
            if (d > 0.0) {
#if FACING
                vec3 n = decode_direction(unpack_octahedral(texelFetch(u_normal_material, ivec2(x, y), 0)));
                if (nearest == 0.0) b.a = n;
                b.eps = max(b.eps, length(n - b.a));
#endif
                nearest = max(nearest, d);
                farthest = min(farthest, d);
            }
        }
    }
    bool covered = nearest > 0.0;
    uint count = 0u;
    uvec4 kept = uvec4(0u);  // verdicts of the first MASKED lights, a bit each
    if (covered) {
        // widened like the tiles' depth ranges: the shading pass rebuilds depths a little differently
        float z0 = view_depth(nearest) * (1.0 - DEPTH_MARGIN) - 1e-5;
        float z1 = view_depth(farthest) * (1.0 + DEPTH_MARGIN) + 1e-5;
        vec2 ndc_step = 2.0 / u_size;
        view_box(vec2(p0) * ndc_step - 1.0, vec2(p1) * ndc_step - 1.0, z0, z1, b.lo, b.hi);
        b.c = (u_inverse_view * vec4(0.5 * (b.lo + b.hi), 1.0)).xyz;
        b.h = 0.5 * length(b.hi - b.lo) * u_view_scale;
        for (uint i = 0u; i < parent.count; ++i) {
            if (keeps(lights[cell_lights[parent.offset + i]], b)) {
                count += 1u;
                // remember the first MASKED verdicts so the writing loop need not test again
                uint bit = i < MASKED ? 1u << (i & 31u) : 0u, word = i >> 5u;
                kept.x |= word == 0u ? bit : 0u;
                kept.y |= word == 1u ? bit : 0u;
                kept.z |= word == 2u ? bit : 0u;
                kept.w |= word == 3u ? bit : 0u;
            }
        }
    }
    uint base = count > 0u ? atomicAdd(block_total, count) : 0u;
    if (base + count > u_block_capacity) {
        block_ranges[index] = CellRange(0u, 0u);  // no room: the host redoes the dispatch
        return;
    }
    uint n = 0u;
    if (count > 0u) {
        for (uint i = 0u; i < min(parent.count, MASKED); ++i) {
            uint word = i >> 5u;
            uint bits = word == 0u ? kept.x : word == 1u ? kept.y : word == 2u ? kept.z : kept.w;
            if (((bits >> (i & 31u)) & 1u) != 0u) {
                block_lights[base + n] = cell_lights[parent.offset + i];
                n += 1u;
            }
        }
        for (uint i = MASKED; i < parent.count; ++i) {
            uint light = cell_lights[parent.offset + i];
            if (keeps(lights[light], b)) {
                block_lights[base + n] = light;
                n += 1u;
            }
        }
    }
    block_ranges[index] = CellRange(base, count);
}
