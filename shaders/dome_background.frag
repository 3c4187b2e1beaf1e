#version 430
// The domes as the background of the forward pass, drawn before its geometry (alpha 0).
#include "common/ibl.glsl"
#include "common/hdr_output.glsl"

uniform mat4 u_inverse_view_projection;
#include "common/gbuffer_textures.glsl"
#if AOV_SPLITS
layout(location = 0)
#endif
out vec4 out_color;

void main() {
    vec3 sky = dome_background_at(u_inverse_view_projection, u_size, gl_FragCoord.xy);
    out_color = vec4(finite_hdr(sky), 0.0);
#if AOV_SPLITS
    split_write(vec3(0.0), vec3(0.0), sky);
#endif
}
