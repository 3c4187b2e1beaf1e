#version 430
// Ground-truth AO (Jimenez et al. 2016) following XeGTAO's MainPass: per slice, search the
// two horizons in screen space, clamp them to the normal's hemisphere and integrate the
// cosine-weighted visibility of the slice in closed form. Output: visibility, 1 = open.
#include "common/gbuffer.glsl"
#include "common/view_space.glsl"

uniform int u_scale;            // 2: AO at half resolution
uniform sampler2D u_noise;  // x, y: slice rotation and step jitter in [0, 1)
uniform int u_slices;
uniform int u_steps;
uniform float u_radius;
uniform float u_power;

const float PI = 3.14159265358979;
const float HALF_PI = 1.5707963267949;
out float out_ao;
// for the blur: the view-space normal and z of this texel's surface (z = 0: nothing drawn)
layout(location = 1) out vec4 out_surface;

float horizon_cos(vec3 P, vec3 V, vec2 frag, float low, float falloff_mul, float falloff_add) {
    ivec2 q = ivec2(floor(frag));
    if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, ivec2(u_size)))) return low;
    float d = texelFetch(u_depth, q, 0).r;
    if (d <= 0.0) return low;
    vec3 delta = view_position_at(vec2(q) + 0.5, d) - P;
    float dist = length(delta);
    float weight = clamp(dist * falloff_mul + falloff_add, 0.0, 1.0);
    return mix(low, dot(delta / dist, V), weight);
}

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy) * u_scale;  // the G-buffer texel this AO texel stands for
    out_surface = vec4(0.0);
    if (!covered(px)) { out_ao = 1.0; return; }
    vec3 P = view_position(px);
    float metallic; uint material;
    vec3 N = view_normal(px, metallic, material);
    out_surface = vec4(N, P.z);
    vec3 V = normalize(-P);
    // the radius in pixels at this depth
    float screen_radius = abs(project_to_window(P + vec3(u_radius, 0.0, 0.0)).x
                              - project_to_window(P).x);
    vec2 noise = texelFetch(u_noise, ivec2(gl_FragCoord.xy) % NOISE_SIZE, 0).xy;
    // XeGTAO's falloff: full weight up to 38.5 % of the radius, none at the radius
    float falloff_range = 0.615 * u_radius;
    float falloff_mul = -1.0 / falloff_range;
    float falloff_add = (u_radius - falloff_range) / falloff_range + 1.0;
    float visibility = 0.0;
    for (int slice = 0; slice < u_slices; ++slice) {
        float phi = (float(slice) + noise.x) * PI / float(u_slices);
        vec2 omega = vec2(cos(phi), sin(phi));
        vec3 dir = vec3(omega, 0.0);
        vec3 ortho = dir - dot(dir, V) * V;
        vec3 axis = normalize(cross(ortho, V));
        vec3 projected = N - axis * dot(N, axis);
        float projected_len = length(projected);
        float cos_n = clamp(dot(projected, V) / projected_len, 0.0, 1.0);
        float n = sign(dot(ortho, projected)) * acos(cos_n);
        float low0 = cos(n + HALF_PI);
        float low1 = cos(n - HALF_PI);
        float h0c = low0, h1c = low1;
        for (int step = 0; step < u_steps; ++step) {
            float s = (float(step) + noise.y) / float(u_steps);
            // at least one pixel away, so the first tap is not the pixel itself
            vec2 offset = omega * max(s * s * screen_radius, 1.0 + float(step));
            vec2 frag = vec2(px) + 0.5;
            h0c = max(h0c, horizon_cos(P, V, frag + offset, low0, falloff_mul, falloff_add));
            h1c = max(h1c, horizon_cos(P, V, frag - offset, low1, falloff_mul, falloff_add));
        }
        float h1 = n + clamp(acos(h0c) - n, -HALF_PI, HALF_PI);
        float h0 = n + clamp(-acos(h1c) - n, -HALF_PI, HALF_PI);
        float arc0 = (cos_n + 2.0 * h0 * sin(n) - cos(2.0 * h0 - n)) / 4.0;
        float arc1 = (cos_n + 2.0 * h1 * sin(n) - cos(2.0 * h1 - n)) / 4.0;
        visibility += projected_len * (arc0 + arc1);
    }
    out_ao = pow(clamp(visibility / float(u_slices), 0.0, 1.0), u_power);
}
