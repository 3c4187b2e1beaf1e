// The loop over lights shared by the forward pass and the deferred lighting pass.
// BLINN_PHONG is defined to 1 by a pass whose shading model is blinn_phong;
// otherwise shading is UsdPreviewSurface.
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/brdf.glsl"
#include "common/light_range.glsl"
#include "common/area_lights.glsl"
#include "common/shadows.glsl"
#include "common/shadow_mask.glsl"

#ifndef BLINN_PHONG
#define BLINN_PHONG 0
#endif
// SHADOWS is 1 where the scene has lights that cast (usdrender.passes.common.shadow_defines):
// without, the lookups are left out of the loops (on llvmpipe their code slows the loop even
// where no light takes it)
#ifndef SHADOWS
#define SHADOWS 1
#endif

Shading prepare_shading(Surface s, vec3 V) {
#if BLINN_PHONG
    return blinn_phong_prepare(s, V);
#else
    return preview_surface_prepare(s, V);
#endif
}

// Where a shadowed light's shadow is looked up: where the light reaches P from in front (a
// distant light facing away or a local light out of range adds nothing to look up a shadow
// for). The shadow mask (shaders/shadow_mask.frag) resolves it where this holds.
bool shadow_reaches(Light light, vec3 P, vec3 N) {
    vec3 from = light.position_kind.xyz - P;
    return light_kind(light) == LIGHT_DISTANT ? dot(N, light.direction_radius.xyz) < 0.0
                                              : dot(from, from) < light_bound2(light)
                                                && front_distance(light, P) > 0.0;
}

#if AOV_SPLITS || LIGHT_PARTS
// shade_prepared below is then the whole light, and the shade_prepared after it also sums it
// by lobe and group for the split AOVs (common/aov_splits.glsl), or its diffuse part for the
// loop's half-rate draw (common/light_rate.glsl)
#define shade_prepared shade_prepared_whole
#endif
// One light's radiance towards the viewer at P, for a point prepared once for all its lights:
// distant lights (positional ones too: LIGHT_POSITIONAL) and points (sphere lights of radius 0)
// by their irradiance along one direction, area lights by their integrals (area_lights.glsl).
// Branches on the light's kind and shaping cost nothing where no pixel of a SIMD group takes
// them (llvmpipe skips them).
vec3 shade_prepared(Shading p, vec3 P, Light light, int index) {
    vec2 weights = HAS_PATH(PATH_WEIGHTED) && light_has(light, LIGHT_WEIGHTED) ? light_details[index].weights.xy : vec2(1.0);
    int kind = light_kind(light);
    vec3 shadow = vec3(1.0);
#if SHADOWS
    if (light_has(light, LIGHT_SHADOWED) && shadow_reaches(light, P, p.N)) {
#if SHADOW_MASK
        shadow = light_shadow_masked(index);
#else
        shadow = light_shadow(index, P, p.N, light.position_kind.xyz, light.direction_radius.xyz);
#endif
    }
#endif
    if (kind == LIGHT_DISTANT) {
        vec3 E = light.radiance.rgb * shadow;
        // a positional one (the camera light) comes from its position: no falloff either
        vec3 L = light_has(light, LIGHT_POSITIONAL) ? normalize(light.position_kind.xyz - P)
                                                    : -light.direction_radius.xyz;
#if BLINN_PHONG
        return blinn_phong_lit(p, L, E, weights);
#else
        return preview_surface_lit(p, L, E, weights);
#endif
    }
    vec3 to_light = light.position_kind.xyz - P;
    float d2 = dot(to_light, to_light);
    vec3 scale = vec3(range_window(d2, light_bound2(light)));
    if (HAS_PATH(PATH_SHAPING) && light_has(light, LIGHT_SHAPED)) {
        scale *= light_shaping(light, light_details[index], -to_light * inversesqrt(max(d2, 1e-30)),
                              sqrt(d2));
    }
    scale *= shadow;
    if (!HAS_PATH(PATH_AREA)
        || (HAS_PATH(PATH_POINT) && kind == LIGHT_SPHERE && light.direction_radius.w <= 0.0)) {
        // a point of intensity I: E = I / d^2
        vec3 L = to_light * inversesqrt(max(d2, 1e-20));
        vec3 E = light.radiance.rgb / max(d2, 1e-8) * scale;
#if BLINN_PHONG
        return blinn_phong_lit(p, L, E, weights);
#else
        return preview_surface_lit(p, L, E, weights);
#endif
    }
#if (LIGHT_PATHS & PATH_AREA) != 0
    AreaTerms t = area_light(p, P, light, index);
#if BLINN_PHONG
    return blinn_phong_area(p, t, light.radiance.rgb * scale, weights);
#else
    return preview_surface_area(p, t, light.radiance.rgb * scale, weights);
#endif
#endif
}

#if AOV_SPLITS || LIGHT_PARTS
#undef shade_prepared
vec3 shade_prepared(Shading p, vec3 P, Light light, int index) {
    split_diffuse = vec3(0.0);
    vec3 c = shade_prepared_whole(p, P, light, index);
#if AOV_SPLITS
    split_light(c, index);
#else
    loop_diffuse += split_diffuse;
#endif
    return c;
}
#endif

#if LIGHT_PARTS
// The Shading of the loop's half-rate draw: its diffuse and specular light before the
// surface's albedo and occlusion, which lighting_upsample.frag applies per pixel.
Shading loop_parts_shading(Shading p) {
    p.diffuse = vec3(1.0);
    p.occlusion = 1.0;
    return p;
}
#endif

vec3 shade_light(Surface s, vec3 V, int index) {
    return shade_prepared(prepare_shading(s, V), s.position, lights[index], index);
}

// False only where the light adds exactly 0 (its window, or behind a one-sided light's
// plane): culled modes skip such lights per pixel.
bool light_reaches(Light light, vec3 P) {
    vec3 to_light = light.position_kind.xyz - P;
    return dot(to_light, to_light) < light_bound2(light) && front_distance(light, P) > 0.0;
}

// Emission plus the distant lights: what every mode applies once per pixel.
vec3 shade_distant(Surface s, vec3 V) {
    Shading p = prepare_shading(s, V);
    vec3 color = s.emissive;
    for (int i = 0; i < u_distant_count; ++i) {
        color += shade_prepared(p, s.position, lights[i], i);
    }
    return color;
}

// One loop over every light (forward pass, fullscreen mode): no culling, the reference.
vec3 shade(Surface s, vec3 camera_position) {
    Shading p = prepare_shading(s, normalize(camera_position - s.position));
    vec3 color = s.emissive;
    for (int i = 0; i < u_light_count; ++i) {
        color += shade_prepared(p, s.position, lights[i], i);
    }
    return color;
}
