#version 430
// Per screen tile, the view-depth range of the covered pixels (empty tiles get min > max) and
// the mask of occupied depth bins.
// One invocation per tile: on llvmpipe a serial loop beats a shared-memory reduction.
#include "common/light_grid.glsl"

layout(local_size_x = 8, local_size_y = 8) in;
#include "common/gbuffer_textures.glsl"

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
    if (nearest == 0.0) {
        tile_depth[i] = TileDepth(vec2(1.0, 0.0), 0u, 0u);
        return;
    }
    // the margin keeps pixels whose depth the shading pass rebuilds a little differently
    // inside the range
    vec2 range = vec2(view_depth(nearest) * (1.0 - DEPTH_MARGIN) - 1e-5,
                      view_depth(farthest) * (1.0 + DEPTH_MARGIN) + 1e-5);
    uint mask = 0u;
    for (int y = p0.y; y < p1.y; ++y) {
        for (int x = p0.x; x < p1.x; ++x) {
            float d = texelFetch(u_depth, ivec2(x, y), 0).r;
            if (d > 0.0) {
                float z = view_depth(d);
                // both neighbours of a pixel near a bin edge, for the same rounding reason
                mask |= 1u << depth_bin(z * (1.0 - DEPTH_MARGIN), range);
                mask |= 1u << depth_bin(z * (1.0 + DEPTH_MARGIN), range);
            }
        }
    }
    tile_depth[i] = TileDepth(range, mask, 0u);
}
