#version 430
// The half-resolution shadow mask brought to full resolution (usdrender/passes/shadow_mask.py):
// pixel p reads the lit fractions computed at its up to four nearest even pixels (texel q of
// the half-resolution mask is pixel 2q) with bilinear weights, where every one of them lies on
// p's surface (normals within SAME_NORMAL, positions within SAME_PLANE of p's tangent plane,
// relative to the view distance) and their lit fractions differ by SMOOTH at most: the shadow
// is smooth there, and the bilinear estimate is within a fraction of that of the filtered one.
// Elsewhere a second draw (EXACT 1), which discards the pixels the first one took, makes the
// pixel's own lookups as at full resolution: for every light at a geometric edge, and at a
// shadow edge for each light whose samples differ by more (the others' estimates stand).
// llvmpipe skips a branch that no pixel of its block takes, and what follows a discard for a
// block whose pixels all discard, so each light's lookups cost only the blocks at its own
// edges. An even pixel copies its own texel.
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/gbuffer.glsl"
#include "common/lights.glsl"
#include "common/deferred.glsl"
#include "common/shadow_mask_draw.glsl"

uniform vec3 u_camera_position;
uniform sampler2DArray u_shadow_mask_half;

const float SAME_NORMAL = 0.95;  // cosine between the normals
const float SAME_PLANE = 0.01;   // distance from p's tangent plane, per unit of view distance
const float SMOOTH = 0.05;       // largest difference between the samples' lit fractions

// Whether the sample at pixel q lies on the surface at P with normal N (view distance d).
bool same_surface(ivec2 q, vec3 P, vec3 N, float d) {
    float depth = texelFetch(u_depth, q, 0).r;
    if (depth <= 0.0) return false;
    vec3 n;
    float metallic;
    uint material;
    unpack_normal_material(texelFetch(u_normal_material, q, 0), n, metallic, material);
    return dot(n, N) >= SAME_NORMAL
           && abs(dot(pixel_position(q, depth) - P, N)) <= SAME_PLANE * d;
}

// The half-resolution mask's layer at texels q0, (q1.x, q0.y), (q0.x, q1.y) and q1.
vec4 samples(ivec2 q0, ivec2 q1, int layer) {
    return vec4(texelFetch(u_shadow_mask_half, ivec3(q0, layer), 0).r,
                texelFetch(u_shadow_mask_half, ivec3(q1.x, q0.y, layer), 0).r,
                texelFetch(u_shadow_mask_half, ivec3(q0.x, q1.y, layer), 0).r,
                texelFetch(u_shadow_mask_half, ivec3(q1, layer), 0).r);
}

// Whether pixel px's samples lie on its surface s: q0, q1 its texels of the half-resolution
// mask, f its bilinear weights (an even pixel: its own texel, on it).
bool on_surface(ivec2 px, Surface s, out ivec2 q0, out ivec2 q1, out vec2 f) {
    q0 = px / 2;
    ivec2 odd = px - 2 * q0;  // 1 where p lies between two samples along that axis
    q1 = min(q0 + odd, textureSize(u_shadow_mask_half, 0).xy - 1);
    f = vec2(odd) * 0.5;
    if (odd == ivec2(0)) return true;  // its own sample
    float d = length(s.position - u_camera_position);
    return same_surface(ivec2(2 * q1.x, 2 * q0.y), s.position, s.normal, d)
           && same_surface(ivec2(2 * q0.x, 2 * q1.y), s.position, s.normal, d)
           && same_surface(2 * q1, s.position, s.normal, d);
}

// Whether a light's four samples v are within SMOOTH of each other.
bool smooth_samples(vec4 v) {
    return max(max(v.x, v.y), max(v.z, v.w)) - min(min(v.x, v.y), min(v.z, v.w)) <= SMOOTH;
}

float bilinear(vec4 v, vec2 f) {
    return mix(mix(v.x, v.y, f.x), mix(v.z, v.w, f.x), f.y);
}

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    float lit[8] = float[8](1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0);
    Surface s;
    bool surface = gbuffer_surface(px, s);
    ivec2 q0, q1;
    vec2 f;
    bool same = surface && on_surface(px, s, q0, q1, f);
    bool estimate = same;  // every light's samples smooth on the pixel's surface
    for (int k = 0; k < u_records && estimate; ++k) {
        estimate = smooth_samples(samples(q0, q1, u_first_record + k));
    }
#if EXACT
    // per light: the estimate where its samples are smooth, its own lookup where not (a light
    // whose samples are smooth over a whole pixel block skips the lookup there)
    if (!surface || estimate) discard;
    for (int k = 0; k < u_records; ++k) {
        int record = u_first_record + k;
        vec4 v = same ? samples(q0, q1, record) : vec4(0.0, 1.0, 0.0, 1.0);
        lit[k] = smooth_samples(v) ? bilinear(v, f) : resolve_record(s, record);
    }
#else
    if (surface && !estimate) discard;  // the exact draw's
    if (surface) {
        for (int k = 0; k < u_records; ++k) {
            lit[k] = bilinear(samples(q0, q1, u_first_record + k), f);
        }
    }
#endif
    write_lit(lit);
}
