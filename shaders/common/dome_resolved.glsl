// The domes' visibility resolved by the dome_occlusion pass (shaders/dome_occlusion.frag) at
// 1/scale resolution, brought to this pixel by depth and normal (DOME_OCCLUSION 2, where its
// output is wired: the lighting pass and SSR's composite), with a sharp lobe's reflection ray
// marched per pixel (common/dome_maps.glsl: a mirror's reflection turns faster than any
// resolve follows). Bound by usdrender.passes.dome_visibility.bind_resolved. Included by
// common/dome_visibility.glsl.
#include "common/surface_upsample.glsl"
#include "common/dome_maps.glsl"
#ifndef DOME_OCCLUSION
#define DOME_OCCLUSION 0
#endif
#if DOME_OCCLUSION == 2
uniform sampler2D u_dome_resolved;  // (diffuse RGB, kernel specular) at texel q for pixel q * scale
uniform int u_dome_resolved_scale;

// The signature of common/dome_visibility.glsl's per-pixel lookup: N is the G-buffer's normal
// here; the diffuse and the specular's kernel are those of the resolved pixels.
vec4 dome_visibility(vec3 P, vec3 N, vec3 R, float roughness) {
    if (!u_dome_occlusion) return vec4(1.0);
    vec4 resolved = upsample_by_surface(u_dome_resolved, ivec2(gl_FragCoord.xy), u_dome_resolved_scale, N);
    return vec4(resolved.rgb, dome_specular_visibility(P, N, R, roughness, resolved.w));
}
#endif
