#version 430
// Shadow maps: the scene's opaque casters, depth only, one indirect multi-draw per map
// (usdrender/gpu/shadow_maps.py); the camera's clipping planes do not apply to the light.
#include "common/scene.glsl"

in vec3 in_position;
in uint in_object;

uniform mat4 u_view_projection;

void main() {
    gl_Position = u_view_projection * (objects[in_object].model * vec4(in_position, 1.0));
}
