#version 430
// Darkens the image towards its corners: colour x (1 - strength x r^2), r^2 = 2 |uv - 0.5|^2
// (1 at the corners).
uniform sampler2D u_source;
uniform float u_strength;
uniform vec2 u_size;
out vec4 out_color;

void main() {
    vec2 uv = gl_FragCoord.xy / u_size;
    float r2 = 2.0 * dot(uv - 0.5, uv - 0.5);
    vec4 c = texelFetch(u_source, ivec2(gl_FragCoord.xy), 0);
    out_color = vec4(c.rgb * (1.0 - u_strength * r2), c.a);
}
