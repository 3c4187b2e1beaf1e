#version 430
// The dome's visibility maps' radiance layers (usdrender/gpu/dome_visibility.py, docs/lights.md
// "Occlusion", "The occluders' bounce"): per texel and direction, the diffuse radiance of the
// face shaders/dome_faces.frag drew there toward the points below it, in the environment's
// units (the records carry each direction's share of the sphere to sum it with): its albedo
// times E(n) / pi, E the irradiance map's times the share of the sky the face sees toward n in
// the depth maps (hard taps, per channel); with u_dome_bounce, what hides the rest adds its
// radiance from the layers lit before (the faces' first bounce: this is then their second).
// Lit here, once per texel, rather than as the faces are drawn: a sphere's thousands of
// triangles a texel or less across each ran the sum over the directions (3 s a frame).
layout(local_size_x = 8, local_size_y = 8) in;
vec2 dome_pixel;
#define DOME_PIXEL dome_pixel
// common/surface.glsl's texture derivatives have no meaning here and go unused: a compute
// shader has no dFdx
#define dFdx(p) ((p) * 0.0)
#define dFdy(p) ((p) * 0.0)
#include "common/ibl.glsl"
#include "common/dome_maps.glsl"

uniform sampler2DArray u_face_albedo;
uniform sampler2DArray u_face_normal;
uniform sampler2DArray u_face_position;
layout(rgba16f) uniform writeonly image2DArray u_radiance;

// The share of the sky P sees over N's hemisphere, per channel and hard per direction, plus
// with u_dome_bounce what hides the rest (u_dome_radiance_maps, the layers lit before).
vec3 seen_sky(vec3 P, vec3 N) {
    vec3 open = vec3(0.0), total = vec3(0.0);
    ivec2 extent = textureSize(u_dome_radiance_maps, 0).xy;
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
            ivec2 at = clamp(ivec2((ndc * 0.5 + 0.5) * vec2(extent)), ivec2(0), extent - 1);
            open += d.share.x * n_w * texelFetch(u_dome_radiance_maps, ivec3(at, layer), 0).rgb;
        }
    }
    return mix(vec3(1.0), open / max(total, vec3(1e-30)), greaterThan(total, vec3(0.0)));
}

void main() {
    ivec3 texel = ivec3(gl_GlobalInvocationID);
    ivec3 size = textureSize(u_face_albedo, 0);
    if (any(greaterThanEqual(texel, size))) return;
    dome_pixel = vec2(texel.xy) + 0.5;
    vec4 albedo = texelFetch(u_face_albedo, texel, 0);
    vec3 radiance = vec3(0.0);
    if (albedo.a > 0.0) {
        vec3 n = normalize(texelFetch(u_face_normal, texel, 0).xyz);
        vec3 P = texelFetch(u_face_position, texel, 0).xyz;
        vec3 irradiance = dome_irradiance(n) / max(u_dome_specular_scale, 1e-30);
        radiance = albedo.rgb * irradiance / PI * seen_sky(P, n);
    }
    imageStore(u_radiance, texel, vec4(radiance, albedo.a > 0.0 ? 1.0 : 0.0));  // a: a face is there
}
