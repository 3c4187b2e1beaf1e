#version 430
// Tiled shading's second culling step: each quarter of a tile keeps the lights of the tile's
// list whose sphere meets the view-space box of the quarter's own pixels. One invocation per
// quarter; its list goes into the quarter's part of the tile's slot (4 x the tile's count).
#include "common/scene.glsl"
#include "common/light_range.glsl"
#include "common/light_grid.glsl"

layout(local_size_x = 8, local_size_y = 8) in;

void main() {
    ivec2 sub = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(sub, u_tiles * 2))) return;
    ivec2 tile = sub / 2;
    int t = tile.y * u_tiles.x + tile.x;
    int q = (sub.y & 1) * 2 + (sub.x & 1);
    CellRange parent = cell_ranges[t];
    uint base = parent.offset * 4u + uint(q) * parent.count;
    SubBox box = sub_boxes[t * 4 + q];
    uint n = 0u;
    if (box.lo.x <= box.hi.x) {
        for (uint i = 0u; i < parent.count; ++i) {
            uint index = cell_lights[parent.offset + i];
            Light light = lights[index];
            vec3 c = (u_view * vec4(light.position_kind.xyz, 1.0)).xyz;
            vec3 d = max(max(box.lo.xyz - c, c - box.hi.xyz), 0.0);
            if (dot(d, d) < light_range2(light)) {
                sub_lights[base + n] = index;
                n += 1u;
            }
        }
    }
    sub_ranges[t * 4 + q] = CellRange(base, n);
}
