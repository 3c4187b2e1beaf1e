// The screen-space shadow mask's side of the light loop (usdrender/passes/shadow_mask.py):
// with SHADOW_MASK 1 (the lighting pass, quality fast, maps wired) a shadowed light's lit
// fraction at this pixel was resolved before the pass, one layer per ShadowLight record, and
// the loop reads that texel instead of filtering the maps.
#include "common/scene.glsl"
#include "common/shadows.glsl"
#include "common/light_rate.glsl"

#ifndef SHADOW_MASK
#define SHADOW_MASK 0
#endif
#if SHADOW_MASK
uniform sampler2DArray u_shadow_mask;

// What multiplies light `index`'s contribution at this fragment's pixel: shadow:color where
// it is hidden, white where lit (as light_shadow), at the pixel the fragment shades.
vec3 light_shadow_masked(int index) {
    int record = int(light_details[index].weights.w);
    float lit = texelFetch(u_shadow_mask, ivec3(shaded_pixel(), record), 0).r;
    return mix(shadow_lights[record].color.rgb, vec3(1.0), lit);
}
#endif
