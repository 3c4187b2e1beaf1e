#version 430
// The nearest and farthest caster of every tile of one shadow-map layer, as window depths
// (reversed Z: x the largest, y the smallest), one mip level per dispatch: level 0 holds tiles
// of 4 x 4 texels read from the depth layer, each coarser level the tiles of the one below
// (usdrender/gpu/shadow_maps.py). common/shadows.glsl proves from them that a pixel's blocker
// search would find no blocker (lit) or only blockers (hidden), and skips its gathers.
// One invocation per tile: on llvmpipe a serial loop beats a shared-memory reduction.
layout(local_size_x = 8, local_size_y = 8) in;

uniform sampler2DArray u_depth;  // the maps' depth layers (level 0's source)
layout(binding = 0, rg32f) uniform readonly image2DArray u_finer;  // the level below (levels above 0)
layout(binding = 1, rg32f) uniform writeonly image2DArray u_range;  // the level being made
uniform int u_layer;
uniform int u_level;
uniform ivec2 u_tiles;  // tiles of this level the map covers

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(p, u_tiles))) return;
    vec2 r = vec2(0.0, 1.0);
    if (u_level == 0) {
        vec2 size = vec2(textureSize(u_depth, 0).xy);
        for (int j = 0; j < 2; ++j) {
            for (int i = 0; i < 2; ++i) {
                vec2 texel = vec2(p * 4 + ivec2(i, j) * 2) + 1.0;  // the corner of 2 x 2 texels
                vec4 z = textureGather(u_depth, vec3(texel / size, float(u_layer)));
                r = vec2(max(r.x, max(max(z.x, z.y), max(z.z, z.w))),
                         min(r.y, min(min(z.x, z.y), min(z.z, z.w))));
            }
        }
    } else {
        ivec2 last = imageSize(u_finer).xy - 1;
        for (int j = 0; j < 2; ++j) {
            for (int i = 0; i < 2; ++i) {
                vec2 q = imageLoad(u_finer, ivec3(min(p * 2 + ivec2(i, j), last), u_layer)).xy;
                r = vec2(max(r.x, q.x), min(r.y, q.y));
            }
        }
    }
    imageStore(u_range, ivec3(p, u_layer), vec4(r, 0.0, 0.0));
}
