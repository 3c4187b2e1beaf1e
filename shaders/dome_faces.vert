#version 430
// The faces the dome's radiance layers are lit on (shaders/dome_faces.frag): what geometry.vert passes
// on but the texture coordinates and the camera's clipping planes, which the maps need not
// (they cut nothing from the sky's view, as the depth maps' shadow_depth.vert).
#include "common/scene.glsl"

in vec3 in_position;
in vec3 in_normal;
in vec4 in_primvar;
in uint in_object;

uniform mat4 u_view_projection;

out vec3 v_world;
out vec3 v_normal;
out vec4 v_primvar;
flat out uint v_object;

void main() {
    Object o = objects[in_object];
    vec4 world = o.model * vec4(in_position, 1.0);
    v_world = world.xyz;
    v_normal = mat3(o.normal_matrix) * in_normal;
    v_primvar = vec4((o.info.w & 1u) != 0u ? o.primvar.rgb : in_primvar.rgb,
                     (o.info.w & 2u) != 0u ? o.primvar.a : in_primvar.a);
    v_object = in_object;
    gl_Position = u_view_projection * world;
}
