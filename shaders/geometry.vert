#version 430
// Shared by the G-buffer and forward passes: one indirect multi-draw for the whole scene,
// per-object data fetched from the Objects SSBO through a per-instance object index.
#include "common/scene.glsl"

in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;
in vec4 in_primvar;
in uint in_object;

uniform mat4 u_view_projection;
uniform vec4 u_clip_planes[8];  // UsdGeomCamera clippingPlanes in world space; enabled on the CPU

out float gl_ClipDistance[8];

out vec3 v_world;
out vec3 v_normal;
out vec2 v_uv;
out vec4 v_primvar;
flat out uint v_object;

void main() {
    Object o = objects[in_object];
    vec4 world = o.model * vec4(in_position, 1.0);
    v_world = world.xyz;
    v_normal = mat3(o.normal_matrix) * in_normal;
    v_uv = in_uv;
    // per-instance values (a point's colour, a primvar inherited from the instance root)
    // replace the vertex primvar's channels the object names (bits as PRIMVAR_RGB, PRIMVAR_A)
    v_primvar = vec4((o.info.w & 1u) != 0u ? o.primvar.rgb : in_primvar.rgb,
                     (o.info.w & 2u) != 0u ? o.primvar.a : in_primvar.a);
    v_object = in_object;
    gl_Position = u_view_projection * world;
    for (int i = 0; i < 8; ++i) gl_ClipDistance[i] = dot(u_clip_planes[i], world);
}
