// One bounce of indirect diffuse light from the reflective shadow maps' virtual point lights
// (usdrender/gpu/indirect_maps.py, docs/lights.md "Indirect light"). INDIRECT is 1 where the
// maps are wired (usdrender.passes.lighting.light_loop_defines); without, the term is 0 and
// none of this is compiled.
//
// A VPL is a diffuse patch of reflected flux F, normal n_p, area A at x_p. A point x of
// normal n receives the irradiance F cos_p cos_x / (pi d^2 + A): the point form factor, with
// A bounding it near the patch as a disk's coaxial form factor A / (pi d^2 + A) does. No
// visibility between the two: light leaks through thin walls (the known limit of the method).
// A VPL in x's own plane gives exactly 0 (cos_p = 0), so a lone plane has no indirect light.
#include "common/constants.glsl"
#include "common/brdf.glsl"
#ifndef BLINN_PHONG
#define BLINN_PHONG 0
#endif
#ifndef INDIRECT
#define INDIRECT 0
#endif
#if INDIRECT
#define MAX_VPLS 1024
#define PATCH_MARGIN 0.02  // of the patch's side (usdrender/scene/radiosity.py has none)
layout(std140, binding = BINDING_VPLS) uniform Vpls {
    vec4 vpl_position[MAX_VPLS];  // xyz, w: the patch's area
    vec4 vpl_normal[MAX_VPLS];
    vec4 vpl_flux[MAX_VPLS];      // rgb: reflected flux
};
uniform int u_vpl_count;

vec3 indirect_irradiance(vec3 P, vec3 N) {
    vec3 E = vec3(0.0);
    for (int i = 0; i < u_vpl_count; ++i) {
        vec4 q = vpl_position[i];
        vec3 d = P - q.xyz;
        float d2 = dot(d, d);
        // both cosines times |d|; a hair off the VPL's plane still counts as in it. The hair
        // grows with the patch's size where the receiver faces away from the VPL: a thin
        // wall's far side (its own VPLs, where the depth buffer's imprecision puts points of
        // the near side) would light the near side in a spot at each VPL; a perpendicular
        // join (a floor lighting its wall) keeps all of its light
        vec3 n_p = vpl_normal[i].xyz;
        float hair = 1e-4 * sqrt(d2) + PATCH_MARGIN * sqrt(q.w) * max(0.0, -dot(n_p, N));
        float cos_p = max(0.0, dot(n_p, d) - hair);
        float cos_x = max(0.0, -dot(N, d));
        E += vpl_flux[i].rgb * (cos_p * cos_x / max(d2 * (PI * d2 + q.w), 1e-30));
    }
    return E;
}
#endif

// The radiance the diffuse lobe reflects of irradiance E (Lambert: the lobe's albedo over pi,
// without the diffuse's Fresnel weight), for a point prepared by prepare_shading.
// In the split AOVs it is the `indirect` AOV, in the default light group (split_indirect).
vec3 indirect_radiance(Shading p, vec3 E) {
#if BLINN_PHONG
    vec3 c = p.diffuse / PI * E;
#else
    vec3 c = p.occlusion * p.diffuse * E;
#endif
#if AOV_SPLITS
    split_indirect = c;
#endif
    return c;
}

// The indirect light of a forward-shaded point.
vec3 indirect_light(Shading p, vec3 P) {
#if INDIRECT
    return indirect_radiance(p, indirect_irradiance(P, p.N));
#else
    return vec3(0.0);
#endif
}
