#version 430
// Hybrid rendering: transparent surfaces drawn forward after deferred lighting, with the
// same Surface, BRDF and light loop, premultiplied over the HDR image.
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/opacity.glsl"
#include "common/brdf.glsl"
#include "common/lights.glsl"
#include "common/ambient.glsl"
#include "common/ibl.glsl"
#include "common/indirect.glsl"
#include "common/fragment_input.glsl"
#include "common/hdr_output.glsl"

uniform vec3 u_camera_position;
out vec4 out_color;

void main() {
    vec3 N = shading_normal();
    uint material = objects[v_object].info.x;
    if (!is_transparent(material)) discard;
    Surface s = fragment_surface(N);
    float alpha = clamp(s.opacity, 0.0, 1.0);
    Shading p = prepare_shading(s, normalize(u_camera_position - s.position));
    vec3 dome = dome_light(p, s.position, 1.0) + indirect_light(p, s.position);
    // clamped before premultiplying: "over" is then a convex mix, never above HDR_MAX
    vec3 radiance = finite_hdr(shade(s, u_camera_position) + ambient_term(s) + dome);
    out_color = vec4(radiance * alpha, alpha);
}
