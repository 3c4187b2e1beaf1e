#version 430
// Luminance (Rec.709 weights) in stops, t = (log2 Y - min_ev) / (max_ev - min_ev) clamped to
// [0, 1], through a five-colour ramp: blue, cyan, green, yellow, red at t = 0, 1/4, ... 1.
// Pixels with Y = 0 (and empty ones) map to t = 0. Alpha is the source's coverage.
uniform sampler2D u_source;
uniform float u_min_ev;
uniform float u_max_ev;
out vec4 out_color;

const vec3 RAMP[5] = vec3[5](vec3(0, 0, 1), vec3(0, 1, 1), vec3(0, 1, 0), vec3(1, 1, 0), vec3(1, 0, 0));

void main() {
    vec4 c = texelFetch(u_source, ivec2(gl_FragCoord.xy), 0);
    float y = dot(c.rgb, vec3(0.2126, 0.7152, 0.0722));
    float t = y > 0.0 ? clamp((log2(y) - u_min_ev) / (u_max_ev - u_min_ev), 0.0, 1.0) : 0.0;
    float x = t * 4.0;
    int i = min(int(floor(x)), 3);
    out_color = vec4(mix(RAMP[i], RAMP[i + 1], x - float(i)), c.a);
}
