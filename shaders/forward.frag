#version 430
// Forward rendering: every fragment loops over every light.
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
#if AOV_SPLITS
layout(location = 0)
#endif
out vec4 out_color;

void main() {
    vec3 N = shading_normal();
    uint material = objects[v_object].info.x;
    // transparent surfaces are drawn by the transparent pass (or opaque, in pipelines that have
    // none: u_transparent_opaque); cutouts are masked below
    if (is_transparent(material) && !u_transparent_opaque) discard;
    Surface s = fragment_surface(N);
    if (cut_out(s)) discard;
    Shading p = prepare_shading(s, normalize(u_camera_position - s.position));
    vec3 dome = dome_light(p, s.position, 1.0) + indirect_light(p, s.position);
    out_color = vec4(finite_hdr(shade(s, u_camera_position) + ambient_term(s) + dome), 1.0);
#if AOV_SPLITS
    split_write(s.emissive, ambient_term(s), vec3(0.0));
#endif
}
