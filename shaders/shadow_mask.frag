#version 430
// The screen-space shadow mask (usdrender/passes/shadow_mask.py): the lit fraction of each
// G-buffer pixel for up to eight shadowed lights, ShadowLight records u_first_record on, one
// colour attachment (a layer of the mask) each. The same lookup and the same test of where the
// light reaches as the light loop's (common/lights.glsl): the lighting pass then reads one
// texel per light. The record index is uniform across the draw, so its records' reads are too.
// Below full resolution (u_step 2 or 4) texel q holds the lit fractions at pixel u_step q, which
// shadow_mask_upsample.frag brings up level by level.
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/gbuffer.glsl"
#include "common/lights.glsl"
#include "common/deferred.glsl"
#include "common/shadow_mask_draw.glsl"

uniform int u_step;     // pixels per mask texel: 1 (full resolution), 2 or 4

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy) * u_step;
    float lit[8] = float[8](1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0);
    Surface s;
    if (gbuffer_surface(px, s)) {
        resolve_lit(s, lit);
    }
    write_lit(lit);
}
