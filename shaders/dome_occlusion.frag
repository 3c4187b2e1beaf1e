#version 430
// The domes' visibility (common/dome_visibility.glsl: diffuse RGB and specular fractions) at
// 1/u_scale of the G-buffer's resolution: texel q resolves G-buffer pixel q * u_scale, as
// common/surface_upsample.glsl reads it back. Empty pixels are open (1). The jittered taps'
// noise is then blurred by shaders/ssao_blur.frag, with the surface written here.
#include "common/deferred.glsl"
#include "common/dome_visibility.glsl"
#include "common/camera.glsl"
uniform int u_scale;
uniform vec3 u_camera_position;

layout(location = 0) out vec4 out_visibility;  // diffuse RGB, specular
layout(location = 1) out vec4 out_surface;  // view-space normal and z, for the blur (0: empty)

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy) * u_scale;
    Surface s;
    if (!gbuffer_surface(px, s)) {
        out_visibility = vec4(1.0);
        out_surface = vec4(0.0);
        return;
    }
    out_surface = vec4(normalize(mat3(u_view) * s.normal), (u_view * vec4(s.position, 1.0)).z);
    // as the lighting pass prepares the point (common/brdf.glsl, common/ibl.glsl)
    vec3 V = normalize(u_camera_position - s.position);
    out_visibility = dome_visibility(s.position, s.normal, reflect(-V, s.normal), max(0.001, s.roughness));
}
