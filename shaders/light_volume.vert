#version 430
// Light volumes: one instanced draw of a low-poly sphere (circumscribing the unit sphere),
// one instance per sphere light, scaled to the light's range.
#include "common/scene.glsl"
#include "common/light_range.glsl"

in vec3 in_position;
uniform mat4 u_view_projection;
flat out int v_light;

void main() {
    v_light = gl_InstanceID + u_distant_count;
    Light light = lights[v_light];
    vec3 world = light.position_kind.xyz + in_position * sqrt(light_bound2(light));
    gl_Position = u_view_projection * vec4(world, 1.0);
}
