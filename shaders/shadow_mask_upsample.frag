#version 430
// A level of the shadow mask from the level below it, at half its resolution
// (usdrender/passes/shadow_mask.py): texel t of this level is pixel p = t u_step (u_step 1 at
// full resolution, 2 at half), texel q of the coarser level pixel 2 q u_step. Texel t reads
// the lit fractions of its up to four nearest coarser texels with bilinear weights, where
// every one of them lies on p's surface (normals within SAME_NORMAL, positions within
// SAME_PLANE of p's tangent plane, relative to the view distance) and their lit fractions
// differ by SMOOTH at most: the shadow is smooth there, and the bilinear estimate is within
// a fraction of that of the filtered one. This draw (EXACT 0) writes those texels and, by
// the depth it writes with them, keeps them from a second draw (EXACT 1), which makes the
// other texels' own lookups as at full resolution: for every light at a geometric edge, and
// at a shadow edge for each light whose samples differ by more (the others' estimates
// stand). llvmpipe tests depth before a shader that neither discards nor writes depth and
// skips a block of pixels that all fail it (a discard inside the shader saved half as much:
// every pixel still ran the test of all its lights first), and it skips a branch that no
// pixel of a block takes, so each light's lookups cost only the blocks at its own edges. A
// texel at even t copies its own coarser texel.
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/gbuffer.glsl"
#include "common/lights.glsl"
#include "common/deferred.glsl"
#include "common/shadow_mask_draw.glsl"
#include "common/coarse_samples.glsl"

uniform vec3 u_camera_position;
uniform sampler2DArray u_shadow_mask_coarse;
uniform int u_step;  // pixels per texel of this level

const float SMOOTH = 0.05;       // largest difference between the samples' lit fractions

// The coarser level's layer at texels q0, (q1.x, q0.y), (q0.x, q1.y) and q1.
vec4 samples(ivec2 q0, ivec2 q1, int layer) {
    return vec4(texelFetch(u_shadow_mask_coarse, ivec3(q0, layer), 0).r,
                texelFetch(u_shadow_mask_coarse, ivec3(q1.x, q0.y, layer), 0).r,
                texelFetch(u_shadow_mask_coarse, ivec3(q0.x, q1.y, layer), 0).r,
                texelFetch(u_shadow_mask_coarse, ivec3(q1, layer), 0).r);
}

// Whether a light's four samples v are within SMOOTH of each other.
bool smooth_samples(vec4 v) {
    return max(max(v.x, v.y), max(v.z, v.w)) - min(min(v.x, v.y), min(v.z, v.w)) <= SMOOTH;
}

void main() {
    ivec2 t = ivec2(gl_FragCoord.xy);
    float lit[8] = float[8](1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0);
    Surface s;
    bool surface = gbuffer_surface(t * u_step, s);
    ivec2 q0, q1;
    vec2 f;
    bool same = surface && on_surface(t, s, textureSize(u_shadow_mask_coarse, 0).xy, u_step,
                                     u_camera_position, q0, q1, f);
#if EXACT
    // the texels the estimate left (the depth test holds the others back): per light, the
    // estimate where its samples are smooth, its own lookup where not (a light whose samples
    // are smooth over a whole pixel block skips the lookup there)
    if (surface) {
        for (int k = 0; k < u_records; ++k) {
            int record = u_first_record + k;
            vec4 v = same ? samples(q0, q1, record) : vec4(0.0, 1.0, 0.0, 1.0);
            lit[k] = same && smooth_samples(v) ? bilinear(v, f) : resolve_record(s, record);
        }
    }
#else
    bool estimate = same;  // every light's samples smooth on the pixel's surface
    for (int k = 0; k < u_records && estimate; ++k) {
        int layer = u_first_record + k;
        estimate = smooth_samples(samples(q0, q1, layer));
    }
    if (surface && !estimate) discard;  // the exact draw's
    if (surface) {
        for (int k = 0; k < u_records; ++k) {
            lit[k] = bilinear(samples(q0, q1, u_first_record + k), f);
        }
    }
#endif
    write_lit(lit);
}
