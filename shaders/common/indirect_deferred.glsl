// The indirect light of a G-buffer pixel: the irradiance the lighting pass gathered at
// 1/u_indirect_scale of the resolution (indirect_gather.frag), upsampled by depth and normal, and
// the specular lobe's incident light likewise, reflected by the pixel's lobes (common/indirect.glsl).
#include "common/indirect.glsl"
#include "common/gbuffer_textures.glsl"
#include "common/surface_upsample.glsl"
#if INDIRECT
uniform sampler2D u_indirect;
uniform sampler2D u_indirect_specular;  // the specular lobe's incident light (indirect_gather.frag)
uniform int u_indirect_scale;
#endif

vec3 indirect_at_pixel(Shading p, ivec2 px) {
#if INDIRECT
    if (u_vpl_count == 0) return vec3(0.0);  // a uniform branch: nothing gathered
    // by depth and normal: the two sides of a join (a floor's foot of a wall, lit by the
    // wall, and the wall's, lit by the floor) are not mixed; texel q is its block's centre,
    // on the depth of pixel q * scale + scale / 2 (indirect_gather.frag)
    int at = u_indirect_scale / 2;
    float where = 0.5 * float(u_indirect_scale);
    return indirect_radiance(p, upsample_by_surface_at(u_indirect, px, u_indirect_scale, p.N, at, where).rgb,
                             upsample_by_surface_at(u_indirect_specular, px, u_indirect_scale, p.N, at,
                                                    where).rgb);
#else
    return vec3(0.0);
#endif
}
