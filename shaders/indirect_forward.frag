#version 430
// The `indirect` AOV of the forward pass: the term forward.frag adds to each fragment
// (common/indirect.glsl's indirect_light), drawn alone when the AOV is asked for, with the
// same surfaces and cut-outs as forward.frag.
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/opacity.glsl"
#include "common/brdf.glsl"
#include "common/lights.glsl"
#include "common/indirect.glsl"
#include "common/fragment_input.glsl"

uniform vec3 u_camera_position;
out vec4 out_color;

void main() {
    vec3 N = shading_normal();
    uint material = objects[v_object].info.x;
    if (is_transparent(material) && !u_transparent_opaque) discard;
    Surface s = fragment_surface(N);
    if (cut_out(s)) discard;
    Shading p = prepare_shading(s, normalize(u_camera_position - s.position));
    out_color = vec4(indirect_light(p, s.position), 0.0);
}
