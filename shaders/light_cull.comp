#version 430
// Bins sphere lights into cells, one invocation per light (scatter): the light's screen
// rectangle bounds the tiles it visits, the tile's depth range and the cell's view-space box
// reject the rest, so the work is proportional to the (light, cell) pairs found rather than
// cells x lights. Run twice: COUNT_PASS 1 counts per cell; after an exclusive prefix sum
// of the counts (offsets), COUNT_PASS 0 writes the light indices. Once a frame has sized
// them, later frames run COUNT_PASS 0 alone into fixed slots per cell (u_capacity).
#include "common/scene.glsl"
#include "common/light_range.glsl"
#include "common/light_grid.glsl"

layout(local_size_x = 64) in;
#include "common/gbuffer_textures.glsl"
uniform float u_near;
uniform uint u_capacity;  // lights a cell's slot holds (one-pass culling); 0: exact lists

// Does the sphere (view-space centre c, squared radius r2) meet the box spanned by the
// NDC rectangle lo..hi between view depths z0 and z1, on the lit side of the plane through c
// with view-space normal n (n = 0: no plane)? A one-sided light's box behind its plane holds
// no pixel it lights.
bool meets(vec3 c, float r2, vec3 n, vec2 lo, vec2 hi, float z0, float z1) {
    vec3 bmin, bmax;
    view_box(lo, hi, z0, z1, bmin, bmax);
    vec3 d = max(max(bmin - c, c - bmax), 0.0);
    vec3 centre = 0.5 * (bmin + bmax), half_size = 0.5 * (bmax - bmin);
    // the box's farthest point in front of the plane, with the margin for rebuilt positions
    float front = dot(centre - c, n) + dot(half_size, abs(n));
    return dot(d, d) < r2 && front > -FRONT_MARGIN * length(centre - c);
}

void add(int cell, uint light) {
#if COUNT_PASS
    atomicAdd(cell_ranges[cell].count, 1u);
#else
    uint slot = atomicAdd(cell_ranges[cell].count, 1u);
    // one-pass culling into fixed slots counts past a full slot (the caller then redoes it)
    if (u_capacity == 0u || slot < u_capacity) cell_lights[cell_ranges[cell].offset + slot] = light;
#endif
}

void main() {
    uint j = gl_GlobalInvocationID.x + uint(u_distant_count);
    if (j >= uint(u_light_count)) return;
    Light light = lights[j];
    float r2 = light_bound2(light);  // the range plus the shape's extent
    if (!(r2 > 0.0)) return;
    float r = sqrt(r2);
    vec3 c = (u_view * vec4(light.position_kind.xyz, 1.0)).xyz;
    float D = -c.z;
    // the plane's normal in view space (inverse transpose: the view may scale)
    vec3 n = one_sided(light) ? transpose(inverse(mat3(u_view))) * light.direction_radius.xyz
                              : vec3(0.0);
    if (D + r <= u_near) return;  // wholly behind the near plane

    // screen rectangle: the projected corners of the light's view-space box, or the whole
    // screen when the box reaches the near plane
    vec2 lo = vec2(-1.0), hi = vec2(1.0);
    if (D - r > u_near) {
        lo = vec2(1e30);
        hi = vec2(-1e30);
        for (int k = 0; k < 8; ++k) {
            vec3 corner = c + r * vec3(k & 1, (k >> 1) & 1, (k >> 2) & 1) * 2.0 - r;
            vec4 clip = u_projection * vec4(corner, 1.0);
            lo = min(lo, clip.xy / clip.w);
            hi = max(hi, clip.xy / clip.w);
        }
    }
    if (any(greaterThan(lo, vec2(1.0))) || any(lessThan(hi, vec2(-1.0)))) return;
    vec2 tile_ndc = 2.0 * float(TILE_SIZE) / u_size;
    ivec2 t0 = clamp(ivec2(floor((lo + 1.0) / tile_ndc)), ivec2(0), u_tiles - 1);
    ivec2 t1 = clamp(ivec2(floor((hi + 1.0) / tile_ndc)), ivec2(0), u_tiles - 1);
    for (int ty = t0.y; ty <= t1.y; ++ty) {
        for (int tx = t0.x; tx <= t1.x; ++tx) {
            TileDepth td = tile_depth[ty * u_tiles.x + tx];
            vec2 zr = td.range;
            float z0 = max(zr.x, D - r), z1 = min(zr.y, D + r);
            if (z0 > z1) continue;  // empty tile, or the light is in front of / behind it
            // 2.5D: does the light's depth span hold any occupied bin? Then only those bins
            // bound the box tested below.
            int b0 = depth_bin(z0, zr), b1 = depth_bin(z1, zr);
            uint span = (b1 == 31 ? 0xFFFFFFFFu : (1u << (b1 + 1)) - 1u) & ~((1u << b0) - 1u);
            uint common_bins = span & td.mask;
            if (common_bins == 0u) continue;
            float bin_width = (zr.y - zr.x) / 32.0;
            z0 = max(z0, (zr.x + float(findLSB(common_bins)) * bin_width) * (1.0 - DEPTH_MARGIN));
            z1 = min(z1, (zr.x + float(findMSB(common_bins) + 1) * bin_width) * (1.0 + DEPTH_MARGIN));
            vec2 nlo = vec2(tx, ty) * tile_ndc - 1.0;
            vec2 nhi = min(nlo + tile_ndc, vec2(1.0));
#if SLICES == 1
            if (meets(c, r2, n, nlo, nhi, z0, z1)) add(cell_index(ivec2(tx, ty), 0), j);
#else
            for (int s = slice_of(z0); s <= slice_of(z1); ++s) {
                vec2 sb = slice_bounds(s);
                float c0 = max(z0, sb.x), c1 = min(z1, sb.y);
                if (c0 <= c1 && meets(c, r2, n, nlo, nhi, c0, c1)) add(cell_index(ivec2(tx, ty), s), j);
            }
#endif
        }
    }
}
