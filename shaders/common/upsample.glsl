// Joint bilateral upsampling (Kopf et al. 2007) of a reduced-resolution effect to the
// G-buffer's resolution: the four nearest low-resolution texels, bilinear weights times a
// depth-similarity weight, so values do not leak across silhouettes. Needs view_z.glsl.
// depth: the full-resolution depth buffer; z: this pixel's view-space z.
#include "common/view_z.glsl"

// Where pixel px lies among the reduced texels, in texel units: each reduced pass (SSAO, SSR)
// computes texel q at G-buffer pixel q * scale, not at its block's centre, so pixel q * scale
// must land on texel q exactly.
vec2 reduced_position(ivec2 px, int scale) {
    return vec2(px) / float(scale);
}

vec4 upsample(sampler2D low, sampler2D depth, ivec2 px, int scale, float z) {
    vec2 c = reduced_position(px, scale);
    ivec2 base = ivec2(floor(c));
    vec2 f = c - vec2(base);
    ivec2 hi = textureSize(low, 0) - 1;
    vec4 sum = vec4(0.0);
    float weight = 0.0;
    for (int j = 0; j < 2; ++j) {
        for (int i = 0; i < 2; ++i) {
            ivec2 q = clamp(base + ivec2(i, j), ivec2(0), hi);
            float dq = texelFetch(depth, q * scale, 0).r;
            float bw = (i == 0 ? 1.0 - f.x : f.x) * (j == 0 ? 1.0 - f.y : f.y);
            float w = dq > 0.0 ? bw * max(0.0, 1.0 - abs(view_z(dq) - z) / (0.05 * abs(z))) : 0.0;
            sum += w * texelFetch(low, q, 0);
            weight += w;
        }
    }
    return weight > 1e-4 ? sum / weight : texelFetch(low, clamp(ivec2(round(c)), ivec2(0), hi), 0);
}
