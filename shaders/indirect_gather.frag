#version 430
// The indirect irradiance of the G-buffer at 1/u_indirect_scale of its resolution: each texel
// gathers the virtual point lights at the centre of the block of pixels it stands for.
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/deferred.glsl"
#include "common/indirect.glsl"

uniform int u_indirect_scale;
out vec4 out_irradiance;

// The world point of pixel px on its depth.
vec3 pixel_point(ivec2 px) {
    vec3 ndc = vec3((vec2(px) + 0.5) / u_size * 2.0 - 1.0, texelFetch(u_depth, px, 0).r);
    vec4 world = u_inverse_view_projection * vec4(ndc, 1.0);
    return world.xyz / world.w;
}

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
        return;
    }
    vec3 P = pixel_point(px);
    if (half_scale > 0) {
        vec3 sum = vec3(0.0);
        bool planar = true;
        for (int j = 0; j < 2; ++j) {
            for (int i = 0; i < 2; ++i) {
                ivec2 q = max(px - ivec2(i, j), ivec2(0));
                vec3 W = pixel_point(q);
                planar = planar && texelFetch(u_depth, q, 0).r > 0.0
                         && abs(dot(s.normal, W - P)) <= 0.05 * length(W - P);
                sum += W;
            }
        }
        if (planar) P = 0.25 * sum;
    }
    out_irradiance = vec4(indirect_irradiance(P, s.normal), 1.0);
}
