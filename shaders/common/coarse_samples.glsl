// A texel of one level from the four samples of the level below it, at half its resolution
// (the shadow mask's upsample, the light loop's half-rate estimate): texel t of the finer level
// is G-buffer pixel t * step, sample q of the coarser one pixel 2 q step. Which samples a texel
// mixes, with what bilinear weights, and whether they lie on its pixel's surface.
#include "common/gbuffer.glsl"
#include "common/gbuffer_textures.glsl"
#include "common/deferred.glsl"
#include "common/gbuffer_inputs.glsl"
#include "common/coarse_select.glsl"

const float SAME_NORMAL = 0.95;  // cosine between the normals
const float SAME_PLANE = 0.01;   // distance from p's tangent plane, per unit of view distance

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

// Whether texel t's samples exist and lie on its pixel's surface s, seen from ``camera``: q0,
// q1 its samples in the coarser level (of ``coarse_size`` texels, common/coarse_select.glsl),
// f its bilinear weights; ``step``: pixels per texel of t's level (an even t: its own sample,
// on it; an odd t on the frame's last row or column: none beyond it, so not).
bool on_surface(ivec2 t, Surface s, ivec2 coarse_size, int step, vec3 camera,
                out ivec2 q0, out ivec2 q1, out vec2 f) {
    if (!coarse_samples(t, coarse_size, q0, q1, f)) return false;
    if (q1 == q0) return true;  // its own sample
    float d = length(s.position - camera);
    int to_pixel = 2 * step;
    return same_surface(ivec2(q1.x, q0.y) * to_pixel, s.position, s.normal, d)
           && same_surface(ivec2(q0.x, q1.y) * to_pixel, s.position, s.normal, d)
           && same_surface(q1 * to_pixel, s.position, s.normal, d);
}

// The bilinear mix of the samples at q0, (q1.x, q0.y), (q0.x, q1.y), q1 (v.x, v.y, v.z, v.w).
float bilinear(vec4 v, vec2 f) {
    return mix(mix(v.x, v.y, f.x), mix(v.z, v.w, f.x), f.y);
}

vec3 bilinear(vec3 v0, vec3 v1, vec3 v2, vec3 v3, vec2 f) {
    return mix(mix(v0, v1, f.x), mix(v2, v3, f.x), f.y);
}

// shading inputs of a sample that count as the pixel's (stored in 10 to 16 bits)
const float SAME_INPUT = 1.0 / 1024.0;

bool near(vec3 a, vec3 b) {
    return all(lessThanEqual(abs(a - b), vec3(SAME_INPUT)));
}

// Whether the sample at pixel q has the shading inputs of s that a light's result depends on
// besides its albedo and occlusion: the material (its constants), metallic, roughness, the
// albedo where s is metallic (its specular colour), and the extended inputs where the
// G-buffer stores them per pixel.
bool same_inputs(ivec2 q, Surface s) {
    vec3 n;
    float metallic;
    uint material;
    unpack_normal_material(texelFetch(u_normal_material, q, 0), n, metallic, material);
    vec4 ar = texelFetch(u_albedo_roughness, q, 0);
    bool same = material == s.material && abs(metallic - s.metallic) <= SAME_INPUT
                && abs(ar.a - s.roughness) <= SAME_INPUT && (s.metallic <= 0.0 || near(ar.rgb, s.albedo));
#ifdef EXTENDED_GBUFFER
    Surface o;
    o.material = material;
    gbuffer_inputs(q, o);
    same = same && near(o.specular, s.specular) && abs(o.ior - s.ior) <= SAME_INPUT
           && abs(o.clearcoat - s.clearcoat) <= SAME_INPUT
           && abs(o.clearcoat_roughness - s.clearcoat_roughness) <= SAME_INPUT;
#endif
    return same;
}

// Whether the sample at pixel q lies on s's surface (view distance d) and has its shading inputs.
bool same_shading(ivec2 q, Surface s, float d) {
    return same_surface(q, s.position, s.normal, d) && same_inputs(q, s);
}
