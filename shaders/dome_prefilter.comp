#version 430
// One level of the domes' GGX chain (usdrender/gpu/dome_maps.py): each texel of the lat-long
// level, as a direction N = V = R, integrates the environment over a GGX lobe of the level's
// roughness, weighted by n.l (Karis 2013). Filtered importance sampling (Krivanek & Colbert
// 2008) reads the environment's mip level whose texels match each sample's solid angle, so a
// fixed number of samples gives no speckles. Roughness 0 copies the environment.
layout(local_size_x = 8, local_size_y = 8) in;
layout(rgba32f) uniform writeonly image2D u_level;  // its unit comes from the binder
uniform sampler2D u_environment;
uniform ivec2 u_level_size;
uniform vec2 u_environment_size;
uniform float u_roughness;
uniform int u_samples;
#include "common/latlong.glsl"

float radical_inverse(uint bits) {
    bits = (bits << 16u) | (bits >> 16u);
    bits = ((bits & 0x55555555u) << 1u) | ((bits & 0xAAAAAAAAu) >> 1u);
    bits = ((bits & 0x33333333u) << 2u) | ((bits & 0xCCCCCCCCu) >> 2u);
    bits = ((bits & 0x0F0F0F0Fu) << 4u) | ((bits & 0xF0F0F0F0u) >> 4u);
    bits = ((bits & 0x00FF00FFu) << 8u) | ((bits & 0xFF00FF00u) >> 8u);
    return float(bits) * 2.3283064365386963e-10;
}

void main() {
    ivec2 px = ivec2(gl_GlobalInvocationID.xy);
    if (px.x >= u_level_size.x || px.y >= u_level_size.y) return;
    vec2 uv = (vec2(px) + 0.5) / vec2(u_level_size);
    if (u_roughness <= 0.0) {
        float lod = max(0.0, log2(u_environment_size.x / float(u_level_size.x)));
        imageStore(u_level, px, vec4(textureLod(u_environment, uv, lod).rgb, 1.0));
        return;
    }
    vec3 N = latlong_direction(uv);
    vec3 up = abs(N.y) < 0.999 ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0);
    vec3 T = normalize(cross(up, N));
    vec3 B = cross(N, T);
    float alpha = u_roughness * u_roughness;
    float a2 = alpha * alpha;
    // a texel's solid angle at the equator, everywhere: the mips are box-filtered in the
    // lat-long, so near the poles their texels still span a full latitude band and the smaller
    // solid angle there would over-blur (measured: +7 % toward a dark pole at roughness 0.6).
    // No +1 lod bias either: it blurred a smooth gradient sky by 2-4 %.
    float texel = 2.0 * LATLONG_PI * LATLONG_PI / (u_environment_size.x * u_environment_size.y);
    vec3 sum = vec3(0.0);
    float weight = 0.0;
    for (int i = 0; i < u_samples; ++i) {
        float x1 = (float(i) + 0.5) / float(u_samples);
        float phi = 2.0 * LATLONG_PI * radical_inverse(uint(i));
        float cos_h = sqrt((1.0 - x1) / (1.0 + (a2 - 1.0) * x1));
        float sin_h = sqrt(max(0.0, 1.0 - cos_h * cos_h));
        vec3 H = (T * cos(phi) + B * sin(phi)) * sin_h + N * cos_h;
        vec3 L = 2.0 * cos_h * H - N;
        float n_dot_l = dot(N, L);
        if (n_dot_l <= 0.0) continue;
        float denom = cos_h * cos_h * (a2 - 1.0) + 1.0;
        float pdf = a2 / (LATLONG_PI * denom * denom) / 4.0;  // D n.h / (4 v.h), V = N
        float sample_angle = 1.0 / (float(u_samples) * pdf);
        float lod = max(0.0, 0.5 * log2(sample_angle / texel));
        sum += textureLod(u_environment, latlong_uv(L), lod).rgb * n_dot_l;
        weight += n_dot_l;
    }
    imageStore(u_level, px, vec4(sum / max(weight, 1e-8), 1.0));
}
