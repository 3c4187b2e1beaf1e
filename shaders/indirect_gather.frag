#version 430
// The indirect irradiance of the G-buffer at 1/u_indirect_scale of its resolution: each texel
// gathers the virtual point lights at the centre of the block of pixels it stands for, about
// the normal and about the specular lobe's direction (common/indirect.glsl), from the view of
// the pixel whose depth and normal the upsample compares.
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/deferred.glsl"
#include "common/indirect.glsl"

uniform int u_indirect_scale;
uniform vec3 u_camera_position;
layout(location = 0) out vec4 out_irradiance;
layout(location = 1) out vec4 out_specular;

void main() {
    // the block's centre, where the upsample's bilinear weights place the texel: the mean of
    // the pixels around it where they lie in one plane (then it is on the surface), else the
    // pixel at the centre's upper right, whose depth and normal the upsample compares
    // (indirect_deferred.glsl). The centre moved there on that pixel's depth is off the
    // surface by up to a pixel's footprint at grazing views, and at a silhouette or a join
    // it can be on neither surface (the join's line itself, which gets no light from either).
    int half_scale = u_indirect_scale / 2;
    ivec2 px = min(ivec2(gl_FragCoord.xy) * u_indirect_scale + half_scale, ivec2(u_size) - 1);
    Surface s;
    if (!gbuffer_surface(px, s)) {
        out_irradiance = vec4(0.0);
        out_specular = vec4(0.0);
        return;
    }
    vec3 P = s.position;
    if (half_scale > 0) {
        vec3 sum = vec3(0.0);
        bool planar = true;
        for (int j = 0; j < 2; ++j) {
            for (int i = 0; i < 2; ++i) {
                ivec2 q = max(px - ivec2(i, j), ivec2(0));
                float depth = texelFetch(u_depth, q, 0).r;
                vec3 W = pixel_position(q, depth);
                planar = planar && depth > 0.0
                         && abs(dot(s.normal, W - P)) <= 0.05 * length(W - P);
                sum += W;
            }
        }
        if (planar) P = 0.25 * sum;
    }
    vec3 D = specular_direction(s.normal, normalize(u_camera_position - s.position), s.roughness);
    vec3 L_spec;
    out_irradiance = vec4(indirect_irradiance(P, s.normal, D, L_spec), 1.0);
    out_specular = vec4(L_spec, 1.0);
}
