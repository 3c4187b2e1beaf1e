#version 430
// What common/shadows.glsl compares against: the caster's distance in world units, along the
// light's direction for an orthographic map (u_light.w = 1), from its centre otherwise.
in vec3 v_world;

uniform vec4 u_light;      // xyz: the light's centre, w: 1 orthographic
uniform vec3 u_direction;  // the direction a distant light travels

out float out_depth;

void main() {
    out_depth = u_light.w > 0.5 ? dot(v_world, u_direction) : length(v_world - u_light.xyz);
}
