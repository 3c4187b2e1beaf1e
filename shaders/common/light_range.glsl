// A sphere light's finite influence: the range R where its irradiance I / d^2 falls to the
// cutoff (lighting.cutoff, in the units of E), and Karis's window (Real Shading in UE4, 2013)
// saturate(1 - (d/R)^4)^2 on top of the physical falloff, so the cut at R is invisible.
// Every lighting mode and the forward pass use these, so modes differ only in speed.
// numpy twins: usdrender/scene/lights.py (light_range, range_window).
#include "common/scene.glsl"
uniform float u_light_cutoff;

float light_range2(Light light) {
    vec3 I = light.radiance.rgb;
    return max(max(I.r, I.g), I.b) / u_light_cutoff;
}

float range_window(float d2, float range2) {
    float x = d2 / max(range2, 1e-30);
    float w = clamp(1.0 - x * x, 0.0, 1.0);
    return w * w;
}
