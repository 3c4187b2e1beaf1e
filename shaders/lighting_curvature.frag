#version 430
// How far the light loop's half-rate parts are from a straight ramp at each sample
// (usdrender/passes/lighting.py, docs/lights.md "Shading rate"): texel q gets the largest
// relative second difference, along x plus along y, of what its pixel 2 q shows of the
// loop, weight * diffuse + specular (its own albedo's lobe as the weight), over the colour
// channels. Bilinear interpolation between samples h apart is off by at most h^2 / 8 times
// |f_xx| + |f_yy| over the cell, and h^2 f'' is a second difference, so lighting_upsample.frag
// bounds its estimate's error by an eighth of its samples' largest value here. A sample
// next to another surface or a shadow's edge gets a large one.
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/gbuffer.glsl"
#include "common/brdf.glsl"
#include "common/lights.glsl"
#include "common/deferred.glsl"

uniform vec3 u_camera_position;
uniform sampler2D u_light_diffuse;   // the parts at half rate: texel q is pixel 2 q
uniform sampler2D u_light_specular;
out float out_curvature;

vec3 shown(ivec2 q, vec3 weight, ivec2 hi) {
    q = clamp(q, ivec2(0), hi);
    return weight * texelFetch(u_light_diffuse, q, 0).rgb + texelFetch(u_light_specular, q, 0).rgb;
}

void main() {
    ivec2 q = ivec2(gl_FragCoord.xy);
    Surface s;
    if (!gbuffer_surface(2 * q, s)) {
        out_curvature = 0.0;  // no surface: no pixel takes the estimate from it
        return;
    }
    vec3 weight = prepare_shading(s, normalize(u_camera_position - s.position)).diffuse;
    ivec2 hi = textureSize(u_light_diffuse, 0) - 1;
    // centred on q, or at the frame's edge on its neighbour (the differences there one-sided)
    ivec2 m = clamp(q, ivec2(1), max(hi - 1, ivec2(1)));
    vec3 cx = shown(ivec2(m.x, q.y), weight, hi), cy = shown(ivec2(q.x, m.y), weight, hi);
    vec3 dx = shown(ivec2(m.x - 1, q.y), weight, hi) + shown(ivec2(m.x + 1, q.y), weight, hi) - 2.0 * cx;
    vec3 dy = shown(ivec2(q.x, m.y - 1), weight, hi) + shown(ivec2(q.x, m.y + 1), weight, hi) - 2.0 * cy;
    vec3 relative = (abs(dx) + abs(dy)) / max(shown(q, weight, hi), vec3(1e-30));
    out_curvature = min(max(max(relative.r, relative.g), relative.b), 65504.0);  // half float
}
