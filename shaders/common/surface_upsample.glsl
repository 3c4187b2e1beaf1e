// Joint bilateral upsampling (Kopf et al. 2007) by depth and normal, for an effect resolved at
// one G-buffer pixel per scale x scale block (texel q at pixel q * scale, as upsample.glsl
// reads them): the four nearest texels, bilinear weights times depth and normal similarity,
// so values leak neither across silhouettes nor across creases. Where no neighbour is alike
// (a thin edge), the most alike of the four.
#include "common/gbuffer.glsl"
#include "common/gbuffer_textures.glsl"
#include "common/view_z.glsl"

// ``normal``: this pixel's, in the G-buffer's (world) space; texel q holds the value at
// ``where`` pixels from its block's corner, with the depth and normal of pixel q * scale + at
// (upsample_by_surface: its first pixel's value, 0.5 and 0, not its block's centre's).
vec4 upsample_by_surface_at(sampler2D low, ivec2 px, int scale, vec3 normal, int at, float where) {
    float z = view_z(texelFetch(u_depth, px, 0).r);
    vec2 c = (vec2(px) + 0.5 - where) / float(scale);
    ivec2 base = ivec2(floor(c));
    vec2 f = c - vec2(base);
    ivec2 hi = textureSize(low, 0) - 1;
    vec4 sum = vec4(0.0);
    float weight = 0.0;
    float best = -1.0;
    vec4 alike = texelFetch(low, clamp(ivec2(round(c)), ivec2(0), hi), 0);
    for (int j = 0; j < 2; ++j) {
        for (int i = 0; i < 2; ++i) {
            ivec2 q = clamp(base + ivec2(i, j), ivec2(0), hi);
            ivec2 g = min(q * scale + at, ivec2(u_size) - 1);
            float dq = texelFetch(u_depth, g, 0).r;
            if (dq <= 0.0) continue;
            vec3 nq;
            float metallic;
            uint material;
            unpack_normal_material(texelFetch(u_normal_material, g, 0), nq, metallic, material);
            float similar = max(0.0, 1.0 - abs(view_z(dq) - z) / (0.05 * abs(z)))
                          * pow(max(dot(nq, normal), 0.0), 8.0);
            float w = (i == 0 ? 1.0 - f.x : f.x) * (j == 0 ? 1.0 - f.y : f.y) * similar;
            vec4 value = texelFetch(low, q, 0);
            sum += w * value;
            weight += w;
            if (similar > best) {
                best = similar;
                alike = value;
            }
        }
    }
    return weight > 1e-4 ? sum / weight : alike;
}

vec4 upsample_by_surface(sampler2D low, ivec2 px, int scale, vec3 normal) {
    return upsample_by_surface_at(low, px, scale, normal, 0, 0.5);
}
