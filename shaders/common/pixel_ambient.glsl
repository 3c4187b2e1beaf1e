// What a G-buffer pixel receives besides its light loop, the same in every deferred shading
// draw (lighting.frag, lighting_lists.frag, lighting_upsample.frag): the ambient term, the
// domes (common/ibl.glsl) and the indirect light (common/indirect_deferred.glsl), under the
// pixel's ambient occlusion ao. Where the lighting pass keeps the domes' reflection for SSR's
// composite (DOME_SPECULAR_OUT), it is written here, beside the dome_light call that computes
// it, so that no draw that shades the domes leaves it unwritten.
#include "common/ambient.glsl"
#include "common/ibl.glsl"
#include "common/indirect_deferred.glsl"

vec3 pixel_ambient(Surface s, Shading p, ivec2 px, float ao) {
    vec3 light = ambient_term(s) * ao + dome_light(p, s.position, ao) + indirect_at_pixel(p, px);
    write_dome_specular(px);
    return light;
}
