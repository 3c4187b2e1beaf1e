#version 430
// The shadow AOV from the G-buffer: Y, the lit fraction of each pixel for the most important
// shadowed light that reaches it (ShadowLight records are in importance order), and up to
// three requested lights' lit fractions (u_aov_records: their records, -1 when a light has no
// maps this frame: lit). Empty pixels are lit.
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/gbuffer.glsl"
#include "common/lights.glsl"
#include "common/deferred.glsl"

uniform int u_shadow_count;
uniform int u_aov_records[3];
out vec4 out_shadow;

float record_lit(int record, Surface s) {
    if (record < 0) return 1.0;
    Light light = lights[int(shadow_lights[record].falloff.w)];
    return shadow_lit(record, s.position, s.normal, light.position_kind.xyz,
                      light.direction_radius.xyz);
}

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    Surface s;
    out_shadow = vec4(1.0);
    if (!gbuffer_surface(px, s)) return;
    for (int k = 0; k < u_shadow_count; ++k) {
        Light light = lights[int(shadow_lights[k].falloff.w)];
        if (light_kind(light) == LIGHT_DISTANT || light_reaches(light, s.position)) {
            out_shadow.x = record_lit(k, s);
            break;
        }
    }
    for (int i = 0; i < 3; ++i) out_shadow[i + 1] = record_lit(u_aov_records[i], s);
}
