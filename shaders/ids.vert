#version 430
// The ids pass's opaque layer: the position exactly as geometry.vert computes it (the same
// expressions, so the depth is the G-buffer's and tests EQUAL) and the object, nothing else.
#include "common/scene.glsl"

in vec3 in_position;
in uint in_object;

uniform mat4 u_view_projection;
uniform vec4 u_clip_planes[8];

out float gl_ClipDistance[8];
flat out uint v_object;

void main() {
    Object o = objects[in_object];
    vec4 world = o.model * vec4(in_position, 1.0);
    v_object = in_object;
    gl_Position = u_view_projection * world;
    for (int i = 0; i < 8; ++i) gl_ClipDistance[i] = dot(u_clip_planes[i], world);
}
