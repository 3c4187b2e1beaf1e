#version 430
// Per screen tile, the view-depth range of the covered pixels (empty tiles get min > max) and
// the mask of occupied depth bins; for tiled shading also the view-space box of each
// quarter's pixels (light_refine.comp).
// One invocation per tile: on llvmpipe a serial loop beats a shared-memory reduction.
#include "common/light_grid.glsl"

layout(local_size_x = 8, local_size_y = 8) in;
uniform sampler2D u_depth;
uniform mat4 u_inverse_projection;
uniform vec2 u_size;

void main() {
    ivec2 tile = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(tile, u_tiles))) return;
    ivec2 p0 = tile * TILE_SIZE;
    ivec2 p1 = min(p0 + TILE_SIZE, textureSize(u_depth, 0));
    float nearest = 0.0, farthest = 2.0;  // reversed Z: larger is nearer
    for (int y = p0.y; y < p1.y; ++y) {
        for (int x = p0.x; x < p1.x; ++x) {
            float d = texelFetch(u_depth, ivec2(x, y), 0).r;
            if (d > 0.0) {
                nearest = max(nearest, d);
                farthest = min(farthest, d);
            }
        }
    }
    int i = tile.y * u_tiles.x + tile.x;
    for (int q = 0; q < 4; ++q) sub_boxes[i * 4 + q] = SubBox(vec4(1e30), vec4(-1e30));
    if (nearest == 0.0) {
        tile_depth[i] = TileDepth(vec2(1.0, 0.0), 0u, 0u);
        return;
    }
    // the margin keeps pixels whose depth the shading pass rebuilds a little differently
    // inside the range
    vec2 range = vec2(view_depth(nearest) * (1.0 - DEPTH_MARGIN) - 1e-5,
                      view_depth(farthest) * (1.0 + DEPTH_MARGIN) + 1e-5);
    uint mask = 0u;
    vec3 lo[4] = vec3[4](vec3(1e30), vec3(1e30), vec3(1e30), vec3(1e30));
    vec3 hi[4] = vec3[4](vec3(-1e30), vec3(-1e30), vec3(-1e30), vec3(-1e30));
    for (int y = p0.y; y < p1.y; ++y) {
        for (int x = p0.x; x < p1.x; ++x) {
            float d = texelFetch(u_depth, ivec2(x, y), 0).r;
            if (d > 0.0) {
                float z = view_depth(d);
                // both neighbours of a pixel near a bin edge, for the same rounding reason
                mask |= 1u << depth_bin(z * (1.0 - DEPTH_MARGIN), range);
                mask |= 1u << depth_bin(z * (1.0 + DEPTH_MARGIN), range);
#if SLICES == 1
                vec4 v = u_inverse_projection * vec4((vec2(x, y) + 0.5) / u_size * 2.0 - 1.0, d, 1.0);
                int q = ((y - p0.y) >= TILE_SIZE / 2 ? 2 : 0) + ((x - p0.x) >= TILE_SIZE / 2 ? 1 : 0);
                lo[q] = min(lo[q], v.xyz / v.w);
                hi[q] = max(hi[q], v.xyz / v.w);
#endif
            }
        }
    }
    tile_depth[i] = TileDepth(range, mask, 0u);
    for (int q = 0; q < 4; ++q) {
        // widened like the depth range: the shading pass rebuilds positions a little differently
        vec3 pad = DEPTH_MARGIN * max(abs(lo[q]), abs(hi[q])) + 1e-5;
        sub_boxes[i * 4 + q] = SubBox(vec4(lo[q] - pad, 0.0), vec4(hi[q] + pad, 0.0));
    }
}
