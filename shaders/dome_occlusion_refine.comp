#version 430
// The texels shaders/dome_occlusion.frag (DOME_REFINE) could not take from the coarser pass:
// each listed texel's visibility looked up in the maps, packed 64 to a group so that every
// lane works (a fragment pass runs whole pixel blocks wherever one of their pixels branches).
layout(local_size_x = 64) in;
vec2 dome_pixel;  // the listed texel, for the jitter's noise (gl_FragCoord in the fragment pass)
#define DOME_PIXEL dome_pixel
// common/surface.glsl's texture derivatives have no meaning here and go unused (no material
// is sampled): a compute shader has no dFdx
#define dFdx(p) ((p) * 0.0)
#define dFdy(p) ((p) * 0.0)
#include "common/deferred.glsl"
#include "common/dome_visibility.glsl"
#include "common/camera.glsl"
#include "common/dome_surface.glsl"
uniform int u_scale;
layout(rgba16f) uniform writeonly image2D u_resolved;
layout(std430, binding = BINDING_DOME_REFINE) buffer DomeRefine {
    uint refine_count;
    uint refine_texels[];
};

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= refine_count) return;
    ivec2 q = ivec2(refine_texels[i] & 0xFFFFu, refine_texels[i] >> 16u);
    dome_pixel = vec2(q) + 0.5;
    Surface s;
    if (gbuffer_surface(q * u_scale, s)) imageStore(u_resolved, q, surface_dome_visibility(s));
}
