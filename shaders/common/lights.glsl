// The loop over lights shared by the forward pass and the deferred lighting pass.
// BLINN_PHONG is defined to 1 by a pass whose shading model is the seed's blinn_phong;
// otherwise shading is UsdPreviewSurface.
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/brdf.glsl"
#include "common/light_range.glsl"

// Direction to the light and the irradiance it delivers to a surface facing it.
void light_at(Light light, vec3 P, out vec3 L, out vec3 E) {
    if (int(light.position_kind.w) == LIGHT_DISTANT) {
        L = -light.direction_radius.xyz;
        E = light.radiance.rgb;
        return;
    }
    // Sphere light as a point source of intensity I: E = I / d^2. Inside the sphere the
    // distance is held at the radius so the irradiance stays finite; the window ends it at
    // the light's range.
    vec3 to_light = light.position_kind.xyz - P;
    float d2 = dot(to_light, to_light);
    L = to_light * inversesqrt(max(d2, 1e-20));
    float r = light.direction_radius.w;
    E = light.radiance.rgb / max(d2, max(r * r, 1e-8)) * range_window(d2, light_range2(light));
}

#ifndef BLINN_PHONG
#define BLINN_PHONG 0
#endif

Shading prepare_shading(Surface s, vec3 V) {
#if BLINN_PHONG
    return blinn_phong_prepare(s, V);
#else
    return preview_surface_prepare(s, V);
#endif
}

// One light's radiance towards the viewer at P, for a point prepared once for all its lights.
vec3 shade_prepared(Shading p, vec3 P, Light light) {
    vec3 L, E;
    light_at(light, P, L, E);
#if BLINN_PHONG
    return blinn_phong_lit(p, L, E);
#else
    return preview_surface_lit(p, L, E);
#endif
}

vec3 shade_light(Surface s, vec3 V, Light light) {
    return shade_prepared(prepare_shading(s, V), s.position, light);
}

// False only where the window is exactly 0: culled modes skip such lights per pixel.
bool light_reaches(Light light, vec3 P) {
    vec3 to_light = light.position_kind.xyz - P;
    return dot(to_light, to_light) < light_range2(light);
}

// Emission plus the distant lights: what every mode applies once per pixel.
vec3 shade_distant(Surface s, vec3 V) {
    Shading p = prepare_shading(s, V);
    vec3 color = s.emissive;
    for (int i = 0; i < u_distant_count; ++i) {
        color += shade_prepared(p, s.position, lights[i]);
    }
    return color;
}

// The seed's loop over every light (forward pass, fullscreen mode).
vec3 shade(Surface s, vec3 camera_position) {
    Shading p = prepare_shading(s, normalize(camera_position - s.position));
    vec3 color = s.emissive;
    for (int i = 0; i < u_light_count; ++i) {
        color += shade_prepared(p, s.position, lights[i]);
    }
    return color;
}
