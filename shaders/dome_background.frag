#version 430
// The domes as the background of the forward pass, drawn before its geometry (alpha 0).
#include "common/ibl.glsl"

uniform mat4 u_inverse_view_projection;
uniform vec2 u_size;
out vec4 out_color;

void main() {
    out_color = vec4(dome_background_at(u_inverse_view_projection, u_size, gl_FragCoord.xy), 0.0);
}
