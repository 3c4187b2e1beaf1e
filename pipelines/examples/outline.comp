#version 430
// A pixel is on an outline when a neighbour (left, right, down, up) is empty while it is not
// (or the other way round), when its view depth leaves the line through its two neighbours on
// one axis by more than depth_threshold x its depth (a second difference: zero on any plane,
// however grazing), or when a neighbour's normal makes a dot below 1 - normal_threshold with
// its own. Outline pixels take the ink colour; the others keep the source.
#include "common/view_space.glsl"
layout(local_size_x = 8, local_size_y = 8) in;
layout(rgba16f) uniform writeonly image2D u_out;
uniform sampler2D u_source;
uniform float u_depth_threshold;
uniform float u_normal_threshold;
uniform vec3 u_ink;

bool inside(ivec2 q) { return all(greaterThanEqual(q, ivec2(0))) && all(lessThan(q, ivec2(u_size))); }

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (!inside(p)) return;
    bool here = covered(p);
    bool edge = false;
    float z = here ? view_position(p).z : 0.0;
    float m; uint id;
    vec3 n = here ? view_normal(p, m, id) : vec3(0.0);
    for (int axis = 0; axis < 2; ++axis) {
        ivec2 step = axis == 0 ? ivec2(1, 0) : ivec2(0, 1);
        ivec2 a = p - step, b = p + step;
        bool ina = inside(a), inb = inside(b);
        bool ca = ina && covered(a), cb = inb && covered(b);
        edge = edge || (ina && ca != here) || (inb && cb != here);
        if (!here) continue;
        if (ca && cb) {
            float za = view_position(a).z, zb = view_position(b).z;
            edge = edge || abs(za + zb - 2.0 * z) > u_depth_threshold * abs(z);
        }
        if (ca) edge = edge || dot(view_normal(a, m, id), n) < 1.0 - u_normal_threshold;
        if (cb) edge = edge || dot(view_normal(b, m, id), n) < 1.0 - u_normal_threshold;
    }
    vec4 c = texelFetch(u_source, p, 0);
    imageStore(u_out, p, edge ? vec4(u_ink, 1.0) : c);
}
