// The stage's DomeLights as image-based lighting (usdrender/gpu/dome_maps.py, docs/lights.md):
// - diffuse: the irradiance map (the domes' radiance convolved with the clamped cosine exactly,
//   envmap.py's irradiance_latlong: lat-long columns, rows from pole to pole inclusive);
// - specular: the split sum (Karis 2013), a lat-long GGX mip chain (level k prefiltered at
//   roughness k / max_lod) times the BRDF table of brdf.glsl's lobe (gpu/brdf_lut.py), for the
//   base lobe and the clearcoat;
// - occlusion: the dome's visibility maps (common/dome_visibility.glsl, where wired) give the
//   fractions of the diffuse and of the reflection the scene leaves open; the AO resource
//   scales the diffuse and gives the specular Lagarde & de Rousiers' (2014) occlusion, the
//   smaller of each pair applies; the material's occlusion scales both, as in Storm.
// The textures and uniforms are bound by DomeLighting.bind.
#include "common/brdf.glsl"
#include "common/dome_visibility.glsl"
#include "common/latlong.glsl"
#include "common/view_ray.glsl"

#ifndef BLINN_PHONG
#define BLINN_PHONG 0
#endif

uniform bool u_dome_enabled;
uniform mat3 u_dome_world_to_env;   // the maps are stored in the first textured dome's frame
uniform float u_dome_specular_scale;
uniform float u_dome_diffuse_scale;
uniform float u_dome_max_lod;
uniform sampler2D u_dome_environment;  // lat-long radiance, mipmapped (the background)
uniform sampler2D u_dome_prefiltered;  // the GGX chain
uniform sampler2D u_dome_brdf;         // A, B, C at (n.v, roughness)
uniform sampler2D u_dome_irradiance;   // E(n), one level

vec3 dome_irradiance(vec3 n) {
    vec2 uv = latlong_uv(u_dome_world_to_env * n);
    // rows at the poles and every pi / (rows - 1) between (envmap.py's sample_irradiance)
    float rows = float(textureSize(u_dome_irradiance, 0).y);
    uv.y = (0.5 + uv.y * (rows - 1.0)) / rows;
    return textureLod(u_dome_irradiance, uv, 0.0).rgb * u_dome_diffuse_scale;
}

// Radiance along a world direction, prefiltered for a GGX lobe of this roughness.
vec3 dome_prefiltered(vec3 dir, float roughness) {
    vec2 uv = latlong_uv(u_dome_world_to_env * dir);
    return textureLod(u_dome_prefiltered, uv, roughness * u_dome_max_lod).rgb * u_dome_specular_scale;
}

// Lagarde & de Rousiers 2014 ("Moving Frostbite to PBR"), with alpha = roughness^2.
float specular_occlusion(float n_dot_v, float ao, float roughness) {
    float alpha = roughness * roughness;
    return clamp(pow(n_dot_v + ao, exp2(-16.0 * alpha - 1.0)) - 1.0 + ao, 0.0, 1.0);
}

// The domes' base-lobe reflection that dome_light added: the split sum times the domes'
// specular visibility, plus what a sharp reflection met where the sky is hidden, times the
// material's occlusion (the screen-space AO's specular occlusion left out: SSR's composite,
// which replaces this where its ray hits, never read the AO). With DOME_SPECULAR_OUT the
// lighting pass writes it per shaded pixel for that composite (usdrender/passes/ssr.py),
// which would otherwise march the sharp lobe's reflection ray a second time.
vec3 dome_specular = vec3(0.0);
#ifndef DOME_SPECULAR_OUT
#define DOME_SPECULAR_OUT 0
#endif
#if DOME_SPECULAR_OUT
layout(rgba16f) uniform writeonly image2D u_dome_specular_out;
#endif
void write_dome_specular(ivec2 px) {
#if DOME_SPECULAR_OUT
    imageStore(u_dome_specular_out, px, vec4(dome_specular, 0.0));
#endif
}

#if AOV_SPLITS
// dome_light below is then the domes' light alone, and the dome_light after it also sums it by
// lobe and group for the split AOVs (common/aov_splits.glsl)
#define dome_light dome_light_whole
#endif
// The domes' radiance towards the viewer for a point P prepared for shading; ``ao`` is the
// screen-space occlusion (1 without one).
vec3 dome_light(Shading p, vec3 P, float ao) {
    if (!u_dome_enabled) return vec3(0.0);
    vec3 R = reflect(-p.V, p.N);
    vec4 visible = dome_visibility(P, p.N, R, p.roughness);  // diffuse RGB, specular
#if BLINN_PHONG
    // Blinn-Phong has no Fresnel to split the dome's light: a Lambert diffuse from the dome, no dome specular
#if AOV_SPLITS
    split_diffuse = p.diffuse / PI * dome_irradiance(p.N) * min(vec3(ao), visible.rgb);
#endif
    return p.diffuse / PI * dome_irradiance(p.N) * min(vec3(ao), visible.rgb);
#else
    vec3 lut = texture(u_dome_brdf, vec2(p.n_dot_e, p.roughness)).rgb;
    vec3 diffuse = p.diffuse * dome_irradiance(p.N) * ((1.0 - p.f0) - (p.f90 - p.f0) * lut.b);
    vec3 specular = dome_prefiltered(R, p.roughness) * (p.f0 * lut.r + p.f90 * lut.g);
    // what a sharp reflection meets where the sky is hidden (common/dome_maps.glsl)
    vec3 reflected = dome_reflected_occluder * u_dome_specular_scale * (p.f0 * lut.r + p.f90 * lut.g);
    dome_specular = p.occlusion * (specular * visible.w + reflected);
    if (HAS_PATH(PATH_COAT) && p.coat > 0.0) {
        vec2 coat = texture(u_dome_brdf, vec2(p.n_dot_e, p.coat_roughness)).rg;
        specular += p.coat * dome_prefiltered(R, p.coat_roughness) * (p.coat_f0 * coat.r + coat.g);
    }
    float so = min(specular_occlusion(p.n_dot_e, ao, p.roughness), visible.w);
#if AOV_SPLITS
    split_diffuse = p.occlusion * (diffuse * min(vec3(ao), visible.rgb));
#endif
    return p.occlusion * (diffuse * min(vec3(ao), visible.rgb) + specular * so + reflected);
#endif
}
#if AOV_SPLITS
#undef dome_light
vec3 dome_light(Shading p, vec3 P, float ao) {
    split_diffuse = vec3(0.0);
    vec3 c = dome_light_whole(p, P, ao);
    split_dome_light(c);
    return c;
}
#endif

// The dome seen directly where no geometry covers a pixel (alpha stays 0 = coverage). The
// environment's mip level follows the pixel's angular footprint ``footprint`` (radians).
uniform bool u_dome_background;

vec3 dome_background(vec3 dir, float footprint) {
    if (!(u_dome_enabled && u_dome_background)) return vec3(0.0);
    float texels = footprint * float(textureSize(u_dome_environment, 0).x) / (2.0 * PI);
    float lod = max(0.0, log2(max(texels, 1e-6)));
    return textureLod(u_dome_environment, latlong_uv(u_dome_world_to_env * dir), lod).rgb *
           u_dome_specular_scale;
}

// dome_background for a pixel of a camera given by its inverse view-projection.
vec3 dome_background_at(mat4 inverse_view_projection, vec2 size, vec2 pixel) {
    vec3 d = view_ray(inverse_view_projection, size, pixel);
    vec3 dx = view_ray(inverse_view_projection, size, pixel + vec2(1.0, 0.0));
    vec3 dy = view_ray(inverse_view_projection, size, pixel + vec2(0.0, 1.0));
    return dome_background(d, max(length(dx - d), length(dy - d)));
}
