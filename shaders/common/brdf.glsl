// Shading models. preview_surface is UsdPreviewSurface, its specular lobe as the specification
// says or, with SPECULAR_STORM (constants.glsl), as Hydra Storm's previewSurface.glslfx evaluates
// it; blinn_phong is the classic Blinn-Phong model (Lambert plus an (n.h)^shininess lobe), kept
// to compare against.
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/constants.glsl"
#include "common/ltc.glsl"
#include "common/aov_splits.glsl"

float schlick_fresnel(float e_dot_h) {
    // (1 - e.h)^5 by multiplication: pow() is exp2(5 log2 x) on llvmpipe, 15 % of a light's cost
    float x = max(0.0, 1.0 - e_dot_h);
    float x2 = x * x;
    return x2 * x2 * x;
}

float ggx_distribution(float roughness, float n_dot_h) {
    float alpha = roughness * roughness;
    float alpha2 = alpha * alpha;
    // n.h^2 (alpha^2 - 1) + 1 written without the cancellation of alpha^2 - 1 in float: at
    // Storm's smallest roughness (alpha^2 = 1e-12) the peak stays finite
    float cos2 = n_dot_h * n_dot_h;
    float denom = (1.0 - cos2) + cos2 * alpha2;
    return (alpha2 + LOBE_EPSILON) / (PI * denom * denom);
}

float smith_schlick(float roughness, float n_dot_l, float n_dot_e) {
    float k = roughness * roughness * 0.5;
    return (n_dot_e / (n_dot_e * (1.0 - k) + k)) * (n_dot_l / (n_dot_l * (1.0 - k) + k));
}

vec3 specular_lobe(vec3 f0, vec3 f90, float roughness, float fresnel,
                   float n_dot_l, float n_dot_e, float n_dot_h) {
    vec3 F = mix(f0, f90, fresnel);
    float D = ggx_distribution(roughness, n_dot_h);
    float G = smith_schlick(roughness, n_dot_l, n_dot_e);
    float denom = 4.0 * n_dot_l * n_dot_e + LOBE_EPSILON;
    return denom > 0.0 ? F * G * D / denom : vec3(0.0);  // spec: 0 where n.l or n.v is 0
}

// Fresnel at normal and grazing incidence of the base specular lobe (metallic and specular
// workflows); also used for screen-space reflections.
void specular_colors(Surface s, Material m, out vec3 f0, out vec3 f90) {
    f0 = s.specular;
    f90 = vec3(1.0);
    if (metallic_workflow(m)) {
        float ior = s.ior;
        float R = (1.0 - ior) / (1.0 + ior);
        // a MaterialX surface's specular weight and colour tint its dielectric lobe
        vec3 dielectric = m.specular_workflow.w > 1.5 ? s.specular : vec3(1.0);
        vec3 spec_color = mix(dielectric, s.albedo, s.metallic);
        f0 = mix(R * R * spec_color, spec_color, s.metallic);
        f90 = spec_color;
    }
}

// What the shading of one point needs from its Surface, whatever the light: worked out once
// per pixel (or fragment) before the loop over lights, which then only adds per-light terms.
struct Shading {
    vec3 N;
    vec3 V;
    float n_dot_e;
    vec3 diffuse;     // preview_surface: albedo / pi, times 1 - metallic (metallic workflow)
    vec3 f0;
    vec3 f90;
    float roughness;
    float coat;       // clearcoat weight; 0: no second lobe
    float coat_roughness;
    float coat_f0;    // ((1 - ior) / (1 + ior))^2
    float occlusion;
    Lobe base;        // the lobes as linearly transformed cosines, for area lights
    Lobe coat_lobe;
};

Shading preview_surface_prepare(Surface s, vec3 V) {
    Material m = materials[s.material];
    Shading p;
    p.N = s.normal;
    p.V = V;
    p.n_dot_e = max(0.0, dot(s.normal, V));
    specular_colors(s, m, p.f0, p.f90);
    p.diffuse = s.albedo / PI;
    if (metallic_workflow(m)) p.diffuse *= 1.0 - s.metallic;
    p.roughness = max(0.001, s.roughness);
    float R = (1.0 - s.ior) / (1.0 + s.ior);
    p.coat = s.clearcoat;
    p.coat_roughness = max(0.001, s.clearcoat_roughness);
    p.coat_f0 = R * R;
    p.occlusion = s.occlusion;
    if (HAS_PATH(PATH_AREA) && u_area_lights) {  // uniform: a scene of distant lights and points skips the lookups
        p.base = ltc_lobe(p.N, V, p.n_dot_e, p.roughness);
        p.coat_lobe = HAS_PATH(PATH_COAT) && p.coat > 0.0 ? ltc_lobe(p.N, V, p.n_dot_e, p.coat_roughness) : p.base;
    }
    return p;
}

// Radiance towards V from irradiance E arriving along L (E measured facing the light);
// ``weights``: the light's inputs:diffuse and inputs:specular.
vec3 preview_surface_lit(Shading p, vec3 L, vec3 E, vec2 weights) {
    vec3 H = normalize(p.V + L);
    float n_dot_l = max(0.0, dot(p.N, L));
    float n_dot_h = max(0.0, dot(p.N, H));
    float e_dot_h = max(0.0, dot(p.V, H));
    float fresnel = schlick_fresnel(e_dot_h);
    vec3 s1 = specular_lobe(p.f0, p.f90, p.roughness, fresnel, n_dot_l, p.n_dot_e, n_dot_h);
    vec3 d = p.diffuse * (1.0 - mix(p.f0, p.f90, fresnel));
    vec3 s2 = vec3(0.0);
    if (HAS_PATH(PATH_COAT) && p.coat > 0.0) {
        s2 = p.coat * specular_lobe(vec3(p.coat_f0), vec3(1.0), p.coat_roughness, fresnel,
                                    n_dot_l, p.n_dot_e, n_dot_h);
    }
#if AOV_SPLITS || LIGHT_PARTS
    split_diffuse = p.occlusion * n_dot_l * (d * weights.x) * E;
#endif
    return p.occlusion * n_dot_l * (d * weights.x + (s1 + s2) * weights.y) * E;
}

// What an area light delivers to a point, from its integrals (lights.glsl, area_light()).
struct AreaTerms {
    float diffuse;     // clamped-cosine form factor: irradiance / (pi L)
    vec3 L;            // the diffuse's representative direction (normalized vector form factor)
    float unclipped;   // |vector form factor|: irradiance / (pi L) facing the light
    float specular;    // integral of the base lobe's LTC over the light
    float coat;        // the same for the clearcoat lobe
    vec2 specular_ab;  // the weights of the lobe's (A, B) for its tail (area_lights.glsl)
    vec2 coat_ab;
    vec3 tint_diffuse;   // the light's texture as each integral sees it (1: untextured)
    vec3 tint_specular;
};

// Radiance towards V from an area light of radiance L_e: Lambert diffuse with Storm's
// (1 - Fresnel) weight at the light's representative direction, and each GGX lobe as its LTC
// integral times its Fresnel-weighted magnitude f0 A + (f90 - f0) B.
vec3 preview_surface_area(Shading p, AreaTerms t, vec3 L_e, vec2 weights) {
    vec3 H = normalize(p.V + t.L);
    float fresnel = schlick_fresnel(max(0.0, dot(p.V, H)));
    vec3 d = p.diffuse * (1.0 - mix(p.f0, p.f90, fresnel)) * (PI * t.diffuse) * t.tint_diffuse;
    vec2 ab = p.base.ab * t.specular_ab, coat_ab = p.coat_lobe.ab * t.coat_ab;
    vec3 s1 = (p.f0 * ab.x + (p.f90 - p.f0) * ab.y) * t.specular * t.tint_specular;
    vec3 s2 = vec3(p.coat * (p.coat_f0 * coat_ab.x + (1.0 - p.coat_f0) * coat_ab.y) * t.coat)
            * t.tint_specular;
#if AOV_SPLITS || LIGHT_PARTS
    split_diffuse = p.occlusion * (d * weights.x) * L_e;
#endif
    return p.occlusion * (d * weights.x + (s1 + s2) * weights.y) * L_e;
}

uniform float u_shininess;
uniform float u_specular_strength;

// Classic Blinn-Phong, for experiments: diffuse is the albedo itself, no energy terms.
Shading blinn_phong_prepare(Surface s, vec3 V) {
    Shading p;
    p.N = s.normal;
    p.V = V;
    p.diffuse = s.albedo;
    p.coat = 0.0;
    return p;
}

vec3 blinn_phong_lit(Shading p, vec3 L, vec3 E, vec2 weights) {
    float diff = max(dot(p.N, L), 0.0);
    vec3 diffuse = diff * E;
    vec3 halfway_dir = normalize(L + p.V);
    float spec = pow(max(dot(p.N, halfway_dir), 0.0), u_shininess);
    vec3 specular = spec * u_specular_strength * E;
#if AOV_SPLITS || LIGHT_PARTS
    split_diffuse = diffuse * p.diffuse * weights.x;
#endif
    return diffuse * p.diffuse * weights.x + specular * weights.y;
}

// Blinn-Phong under an area light: diffuse from the light's irradiance (its clamped
// form factor), the highlight at its representative direction scaled by the irradiance
// facing it, as for a point light.
vec3 blinn_phong_area(Shading p, AreaTerms t, vec3 L_e, vec2 weights) {
    vec3 E = PI * L_e * t.tint_diffuse;
    float spec = pow(max(dot(p.N, normalize(t.L + p.V)), 0.0), u_shininess);
#if AOV_SPLITS || LIGHT_PARTS
    split_diffuse = p.diffuse * (t.diffuse * E) * weights.x;
#endif
    return p.diffuse * (t.diffuse * E) * weights.x + spec * u_specular_strength * (t.unclipped * E) * weights.y;
}
