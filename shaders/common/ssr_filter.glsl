// The traced reflections around a full-resolution pixel, filtered as they are brought up: a
// (2 r + 2)^2 neighbourhood of trace texels, weighted by a Gaussian of width sigma (trace
// texels, grown with the roughness by the caller: a rough surface averages more), by depth
// similarity (no leaking across silhouettes) and by normal similarity (no leaking across
// creases). Hits and misses then blend over a few pixels instead of meeting in the steps of
// the trace's grid, and the per-pixel jitter of the ray starts averages out.
#include "common/view_space.glsl"
#include "common/upsample.glsl"
vec4 filtered_reflection(sampler2D trace, sampler2D depth, ivec2 px, int scale, float z,
                         vec3 normal, float sigma, int radius) {
    vec2 c = reduced_position(px, scale);
    ivec2 base = ivec2(floor(c));
    ivec2 hi = textureSize(trace, 0) - 1;
    vec4 sum = vec4(0.0);
    float weight = 0.0;
    for (int j = -radius; j <= radius + 1; ++j) {
        for (int i = -radius; i <= radius + 1; ++i) {
            ivec2 q = clamp(base + ivec2(i, j), ivec2(0), hi);
            ivec2 g = q * scale;
            float dq = texelFetch(depth, g, 0).r;
            if (dq <= 0.0) continue;
            vec2 offset = (vec2(q) - c) / sigma;
            float w = exp(-0.5 * dot(offset, offset));
            w *= max(0.0, 1.0 - abs(view_z(dq) - z) / (0.05 * abs(z)));
            float metallic; uint material;
            w *= pow(max(dot(view_normal(g, metallic, material), normal), 0.0), 8.0);
            sum += w * texelFetch(trace, q, 0);
            weight += w;
        }
    }
    return weight > 1e-4 ? sum / weight : vec4(0.0);
}
