// A light's finite influence: the range R where the irradiance of a point of its intensity I
// (its radiance times its projected area and the shaping's peak) falls to the cutoff
// (lighting.cutoff, in the units of E), widened by the extent of its shape, and Karis's window
// (Real Shading in UE4, 2013) saturate(1 - (d/R)^4)^2 on top of the physical falloff, with d
// the distance to the light's centre, so the cut at the bound is invisible. Every lighting
// mode, the culling and the forward pass use these, so modes differ only in speed.
// numpy twins: usdrender/scene/lights.py (light_range, light_extent, range_window).
#include "common/scene.glsl"
uniform float u_light_cutoff;

float light_range2(Light light) {
    vec3 I = light.radiance.rgb * light.radiance.w;
    return max(max(I.r, I.g), I.b) / u_light_cutoff;
}

// Squared radius of the sphere around the light's centre beyond which it adds nothing.
float light_bound2(Light light) {
    float R = sqrt(light_range2(light)) + light.axis_u_extent.w;
    return R * R;
}

// Rect and disk lights emit only to the side their direction points to: a point behind their
// plane (or in it) gets exactly 0 from them (area_lights.glsl), so no list need hold them there.
bool one_sided(Light light) {
    int kind = int(light.position_kind.w) & 7;
    return kind == LIGHT_RECT || kind == LIGHT_DISK;
}

// How far P lies in front of the light's emitting plane (> 0: lit side); +1 for lights that
// are not one-sided.
float front_distance(Light light, vec3 P) {
    return one_sided(light) ? dot(P - light.position_kind.xyz, light.direction_radius.xyz) : 1.0;
}

float range_window(float d2, float range2) {
    float x = d2 / max(range2, 1e-30);
    float w = clamp(1.0 - x * x, 0.0, 1.0);
    return w * w;
}
