#version 430
// The indirect irradiance of the G-buffer at 1/u_indirect_scale of its resolution: each texel
// gathers the virtual point lights at the centre of the block of pixels it stands for.
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/deferred.glsl"
#include "common/indirect.glsl"

uniform int u_indirect_scale;
out vec4 out_irradiance;

void main() {
    // the pixel nearest the texel's centre, which is where the upsample's bilinear weights
    // place the texel: the point is moved there on the pixel's depth (off by under a pixel's
    // footprint, not the half pixel between the two)
    vec2 centre = (floor(gl_FragCoord.xy) + 0.5) * float(u_indirect_scale);
    ivec2 px = min(ivec2(centre), ivec2(u_size) - 1);
    Surface s;
    if (!gbuffer_surface(px, s)) {
        out_irradiance = vec4(0.0);
        return;
    }
    vec3 ndc = vec3(centre / u_size * 2.0 - 1.0, texelFetch(u_depth, px, 0).r);
    vec4 world = u_inverse_view_projection * vec4(ndc, 1.0);
    out_irradiance = vec4(indirect_irradiance(world.xyz / world.w, s.normal), 1.0);
}
