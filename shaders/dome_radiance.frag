#version 430
// The dome's visibility maps' colour (usdrender/gpu/dome_visibility.py, docs/lights.md
// "Occlusion", "The occluders' bounce"): per texel, the radiance the caster that hides the sky
// there reflects diffusely of the domes' light toward the points below it, in the
// environment's units (the records carry each direction's share of the sphere to sum it
// with): its albedo times E(n) / pi. Drawn are the faces turned away from the map's direction
// (a double-sided one turned so), nearest the sky first: the side a hidden point sees, a
// sphere's underside from above, a floor's top from under it. E is the irradiance map's
// times the fraction of the sky the face sees toward n in the depth maps drawn before (hard
// taps, luminance-weighted): a sphere's underside over a floor sees the floor, not the sky's
// ground, and reflects none of the dome's own light.
#include "common/diffuse_albedo.glsl"
#include "common/ibl.glsl"
#include "common/dome_maps.glsl"

in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
in vec4 v_primvar;
flat in uint v_object;

uniform vec3 u_map_direction;  // toward the sky the map is seen from (world)
layout(location = 0) out vec4 out_radiance;

// The luminance-weighted share of the sky P sees over N's hemisphere, hard per direction, per
// channel; with u_dome_bounce, what hides the rest adds its radiance from the maps' colour
// drawn before (the occluders' first bounce: this draw is then their second).
vec3 open_sky(vec3 P, vec3 N) {
    vec3 open = vec3(0.0), total = vec3(0.0);
    float size = float(textureSize(u_dome_radiance_maps, 0).x);
    for (int i = 0; i < u_dome_direction_count; ++i) {
        DomeDirection d = dome_directions[i];
        float n_w = dot(N, d.direction.xyz);
        if (n_w <= 0.0) continue;
        int layer;
        vec3 sky = d.direction.w * n_w * dome_direction_colour(d);
        total += sky;
        if (dome_direction_open(i, P, N, n_w, layer)) {
            open += sky;
        } else if (u_dome_bounce) {
            vec4 X = vec4(P, 1.0);
            vec2 ndc = vec2(dot(dome_directions[layer].map_x, X), dot(dome_directions[layer].map_y, X));
            ivec2 at = clamp(ivec2((ndc * 0.5 + 0.5) * size), ivec2(0), ivec2(size - 1.0));
            open += d.share.x * n_w * texelFetch(u_dome_radiance_maps, ivec3(at, layer), 0).rgb;
        }
    }
    return mix(vec3(1.0), open / max(total, vec3(1e-30)), greaterThan(total, vec3(0.0)));
}

void main() {
    vec3 n = normalize(v_normal);
    if (dot(n, u_map_direction) > 0.0) {
        if (objects[v_object].info.y == 0u) discard;  // a single-sided face toward the sky
        n = -n;
    }
    vec3 irradiance = dome_irradiance(n) / max(u_dome_specular_scale, 1e-30);
    out_radiance = vec4(diffuse_albedo(v_object, v_primvar) * irradiance / PI * open_sky(v_world, n), 1.0);
}
