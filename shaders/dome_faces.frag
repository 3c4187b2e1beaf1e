#version 430
// The casters that hide the sky from the dome's visibility maps' points, per texel and
// direction (usdrender/gpu/dome_visibility.py, docs/lights.md "Occlusion", "The occluders'
// bounce"): the faces turned away from the map's direction (a double-sided face turned so),
// nearest its sky first, which is the side a hidden point below them sees (a sphere's
// underside from above, a floor's top from under it): their diffuse albedo, normal and
// position, which shaders/dome_radiance.comp lights. Drawn with shaders/dome_faces.vert.
#include "common/diffuse_albedo.glsl"

in vec3 v_world;
in vec3 v_normal;
in vec4 v_primvar;
flat in uint v_object;

uniform vec3 u_map_direction;  // toward the sky the map is seen from (world)
layout(location = 0) out vec4 out_albedo;    // rgb, a: 1 where a face was drawn
layout(location = 1) out vec4 out_normal;    // xyz: turned away from the map's direction
layout(location = 2) out vec4 out_position;  // world

void main() {
    vec3 n = normalize(v_normal);
    if (dot(n, u_map_direction) > 0.0) {
        if (objects[v_object].info.y == 0u) discard;  // a single-sided face toward the sky
        n = -n;
    }
    out_albedo = vec4(diffuse_albedo(v_object, v_primvar), 1.0);
    out_normal = vec4(n, 0.0);
    out_position = vec4(v_world, 1.0);
}
