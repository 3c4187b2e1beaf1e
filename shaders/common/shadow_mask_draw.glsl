// The colour attachments of a shadow-mask draw (usdrender/gpu/shadow_mask.py): attachment k
// is the mask's layer for record u_first_record + k, for the u_records (at most 8) of the draw.
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/lights.glsl"

uniform int u_first_record;
uniform int u_records;
layout(location = 0) out float out_lit0;
layout(location = 1) out float out_lit1;
layout(location = 2) out float out_lit2;
layout(location = 3) out float out_lit3;
layout(location = 4) out float out_lit4;
layout(location = 5) out float out_lit5;
layout(location = 6) out float out_lit6;
layout(location = 7) out float out_lit7;

void write_lit(float lit[8]) {
    out_lit0 = lit[0];
    out_lit1 = lit[1];
    out_lit2 = lit[2];
    out_lit3 = lit[3];
    out_lit4 = lit[4];
    out_lit5 = lit[5];
    out_lit6 = lit[6];
    out_lit7 = lit[7];
}

// The lit fraction of s for ShadowLight `record`: the light loop's lookup where the light
// reaches (common/lights.glsl shadow_reaches), 1 elsewhere.
float resolve_record(Surface s, int record) {
    Light light = lights[int(shadow_lights[record].falloff.w)];
    if (!shadow_reaches(light, s.position, s.normal)) return 1.0;
    return shadow_lit(record, s.position, s.normal, light.position_kind.xyz, light.direction_radius.xyz);
}

// The lit fraction of s for each record of the draw.
void resolve_lit(Surface s, inout float lit[8]) {
    for (int k = 0; k < u_records; ++k) {
        lit[k] = resolve_record(s, u_first_record + k);
    }
}
