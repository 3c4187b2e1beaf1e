// The indirect light of a G-buffer pixel: the irradiance the lighting pass gathered at
// 1/u_indirect_scale of the resolution (indirect_gather.frag), upsampled by depth, times the
// pixel's diffuse lobe (common/indirect.glsl).
#include "common/indirect.glsl"
#include "common/gbuffer_textures.glsl"
#include "common/upsample.glsl"
#if INDIRECT
uniform sampler2D u_indirect;
uniform int u_indirect_scale;
#endif

vec3 indirect_at_pixel(Shading p, ivec2 px) {
#if INDIRECT
    if (u_vpl_count == 0) return vec3(0.0);  // a uniform branch: nothing gathered
    float depth = texelFetch(u_depth, px, 0).r;
    return indirect_radiance(p, upsample(u_indirect, u_depth, px, u_indirect_scale, view_z(depth)).rgb);
#else
    return vec3(0.0);
#endif
}
