// The dome's visibility (usdrender/gpu/dome_visibility.py, docs/lights.md "Occlusion") at a
// point: the fractions of its diffuse and specular light the scene leaves open, from the
// directions' maps (common/dome_maps.glsl). DOME_OCCLUSION 1 looks the maps up per pixel; 2
// reads what the dome_occlusion pass resolved from them at a reduced resolution
// (common/dome_resolved.glsl), a sharp lobe's reflection ray still per pixel; 0 (nothing
// wired) compiles it out: every fraction 1. DOME_SHARP_RAY 0 (the dome_occlusion pass's
// resolve) leaves the sharp lobes' ray out: the lighting pass adds it per pixel.
#ifndef DOME_OCCLUSION
#define DOME_OCCLUSION 0
#endif
#ifndef DOME_SHARP_RAY
#define DOME_SHARP_RAY 1
#endif
// included whatever the mode (an include is expanded once, whatever #if it sits in)
#include "common/dome_maps.glsl"
#include "common/dome_resolved.glsl"

#if DOME_OCCLUSION == 1
// (diffuse R, G, B, specular) visibility of the dome at P with normal N: the unoccluded
// fraction, per channel, of Σ wᵢ cᵢ max(0, N.dᵢ) (the irradiance, cᵢ the sky's colour over its
// luminance toward dᵢ: the part of the sky hidden has its own colour, a floor hides a beige
// ground and leaves a blue sky), plus where the maps carry their occluders' radiance Lᵢ, what
// those reflect, Σ sᵢ Lᵢ (1 − Vᵢ) max(0, N.dᵢ) over the same sum (sᵢ the direction's share
// of the sphere: the first bounce of the dome's light, relative to its irradiance), and of Σ wᵢ max(0, N.dᵢ) exp(κ (R.dᵢ − 1)) (a kernel around
// the reflection R as wide as the GGX lobe, α = roughness², κ = 1 / (2 α²), but never narrower
// than the directions resolve).
vec4 dome_visibility(vec3 P, vec3 N, vec3 R, float roughness) {
    if (!u_dome_occlusion) return vec4(1.0);
    float alpha = roughness * roughness;
    float kappa = min(0.5 / max(alpha * alpha, 1e-6), u_dome_lobe_limit);
    vec3 diffuse_visible = vec3(0.0), diffuse_total = vec3(0.0);
    vec3 sums = vec3(0.0);  // diffuse total (luminance), specular visible, specular total
    for (int i = 0; i < u_dome_direction_count; ++i) {
        DomeDirection d = dome_directions[i];
        float n_w = dot(N, d.direction.xyz);
        if (n_w <= 0.0) continue;
        vec3 hidden;
        float v = dome_direction_visible(i, P, N, n_w, hidden);
        float r_w = dot(d.direction.xyz, R);
        vec2 weight = d.direction.w * n_w * vec2(1.0, exp(kappa * (r_w - 1.0)));
        vec3 coloured = weight.x * dome_direction_colour(d);
        // the occluders' bounce: their radiance where the sky is hidden (share x radiance
        // estimates the plain integral as weight x colour estimates the sky's)
        diffuse_visible += coloured * v + (d.share.x * n_w * (1.0 - v)) * hidden;
        diffuse_total += coloured;
        sums += vec3(weight.x, weight.y * v, weight.y);
    }
    if (sums.x <= 0.0) return vec4(1.0);
    vec3 diffuse_rgb = mix(vec3(1.0), diffuse_visible / max(diffuse_total, vec3(1e-30)),
                           greaterThan(diffuse_total, vec3(0.0)));
    // the luminance's: Σ wᵢ cᵢ has a luminance of Σ wᵢ
    float diffuse = min(1.0, dot(diffuse_visible, REC709_LUMA) / sums.x);
    // where the kernel reaches no direction, the diffuse fraction stands in
    const float KERNEL_FLOOR = 1e-4;
    float specular = (sums.y + KERNEL_FLOOR * sums.x * diffuse) / max(sums.z + KERNEL_FLOOR * sums.x, 1e-20);
#if DOME_SHARP_RAY
    // a lobe narrower than the directions resolve: its own ray decides the share of it the
    // kernel cannot follow (all of a mirror's)
    specular = dome_specular_visibility(P, N, R, roughness, specular);
#endif
    return vec4(diffuse_rgb, specular);
}
#elif DOME_OCCLUSION == 0
vec4 dome_visibility(vec3 P, vec3 N, vec3 R, float roughness) { return vec4(1.0); }
#endif
