// Shadow-map lookups shared by every lighting mode, forward and transparent (docs/lights.md,
// "Shadows"). Maps are depth only; shadow_gather turns their window depths into the caster's
// distance from the light in world units: along the light's direction for a distant light's
// cascades, from the light's centre for perspective maps and cube faces. Records are packed by usdrender/gpu/shadow_maps.py; a light's LightDetail
// weights.w indexes its ShadowLight, and only lights flagged LIGHT_SHADOWED read one.
// Filtering is PCSS (Fernando 2005): a blocker search (3 x 3 gathers), then a PCF kernel
// (5 x 5 gathers, a disc of them for round lights) as wide as the
// penumbra the light's size casts from the blockers' mean depth; every tap is a textureGather
// compared against the receiver's plane (receiver-plane depth bias), bilinearly weighted.
#include "common/scene.glsl"

struct ShadowLight {
    vec4 maps;     // x: first ShadowMap, y: map count, z: 0 cascades, 1 perspective, 2 cube,
                   // w: 1 filters over a disc (round lights), 0 over a box (rect lights)
    vec4 size;     // xy: penumbra size: tan(half angle) (distant), world half sizes along the
                   // map's axes (others)
    vec4 color;    // rgb: shadow:color
    vec4 falloff;  // x: shadow:distance (<= 0: none), y: shadow:falloff (<= 0: none), z: gamma,
                   // w: the light's index in the Lights buffer
};
// SHADOW_RECORDS_UNIFORM 1: the records in uniform blocks, for a program whose every pixel
// reads the same record in turn (shaders/shadow_mask.frag), which llvmpipe then loads once for
// all its lanes instead of once per lane; the plan must fit (usdrender/gpu/shadow_maps.py)
#ifndef SHADOW_RECORDS_UNIFORM
#define SHADOW_RECORDS_UNIFORM 0
#endif
const int MAX_UNIFORM_SHADOW_LIGHTS = 256;  // ShadowSettings.budget's bound: 16 KiB
const int MAX_UNIFORM_SHADOW_MAPS = 512;    // 64 KiB, the smallest uniform block GL allows
#if SHADOW_RECORDS_UNIFORM
layout(std140, binding = BINDING_SHADOW_LIGHTS) uniform ShadowLights {
    ShadowLight shadow_lights[MAX_UNIFORM_SHADOW_LIGHTS];
};
#else
layout(std430, binding = BINDING_SHADOW_LIGHTS) readonly buffer ShadowLights {
    ShadowLight shadow_lights[];
};
#endif
struct ShadowMap {
    mat4 view_projection;  // world to the map's clip space
    vec4 right_layer;      // xyz: the map's x axis (world), w: layer in its array
    vec4 up_scale;         // xyz: the map's y axis, w: map size / array size
    vec4 info;             // x: size in texels, y: texel (world, or per unit distance),
                           // z: 1 orthographic, w: the depth an orthographic map spans
    vec4 linear;           // xy: window depth z to distance: ortho x + y z, else x / (z + y)
                           // along the map's axis; z: tan of a perspective map's half angle
};
#if SHADOW_RECORDS_UNIFORM
layout(std140, binding = BINDING_SHADOW_MAPS) uniform ShadowMaps {
    ShadowMap shadow_maps[MAX_UNIFORM_SHADOW_MAPS];
};
#else
layout(std430, binding = BINDING_SHADOW_MAPS) readonly buffer ShadowMaps {
    ShadowMap shadow_maps[];
};
#endif
uniform sampler2DArray u_shadow_maps;   // cascades and perspective maps
uniform sampler2DArray u_shadow_cubes;  // cube faces, six layers per light (+X -X +Y -Y +Z -Z)

const float SHADOW_NORMAL_OFFSET = 1.5;  // texels along the normal at grazing light (Holbert)
const float SHADOW_DEPTH_BIAS = 1.0;     // texels, on top of the receiver plane's slope
const float SHADOW_MIN_FILTER = 0.75;    // texels: the PCF radius of a point light
const float SHADOW_MAX_FILTER = 24.0;    // texels: the widest blocker search and PCF radius
const float SHADOW_MAX_SLOPE = 8.0;      // receiver depth per lateral texel, clamped
const float SHADOW_CASCADE_BLEND = 0.1;  // the outer part of a cascade blended into the next

// The casters' distances in the 2 x 2 texels from texel `base` (gather order: (0, 1), (1, 1),
// (1, 0), (0, 0)): the stored window depth made linear by the map's projection, and for a
// perspective map or cube face stretched from the distance along the map's axis to the
// distance along each texel's ray (what the maps stored when they held distances).
vec4 shadow_gather(ShadowMap m, bool cube, vec2 base) {
    float size = m.info.x;
    vec3 coord = vec3((base + 1.0) / size * m.up_scale.w, m.right_layer.w);
    vec4 z = cube ? textureGather(u_shadow_cubes, coord) : textureGather(u_shadow_maps, coord);
    if (m.info.z > 0.5) return m.linear.x + m.linear.y * z;
    vec4 along = m.linear.x / (z + m.linear.y);
    // the texel centres' ray slopes (tan) along the map's axes
    vec2 lo = ((base + 0.5) * (2.0 / size) - 1.0) * m.linear.z;
    vec2 hi = lo + (2.0 / size) * m.linear.z;
    vec4 x = vec4(lo.x, hi.x, hi.x, lo.x), y = vec4(hi.y, hi.y, lo.y, lo.y);
    return along * sqrt(1.0 + x * x + y * y);
}

// Lit fraction of 2 x 2 texels around texel coordinate t, bilinearly weighted: each texel lit
// where the caster is no nearer than the receiver's plane there (minus the bias).
float shadow_tap(ShadowMap m, bool cube, vec2 t, float expected) {
    vec2 base = clamp(floor(t - 0.5), vec2(0.0), vec2(m.info.x - 2.0));
    vec4 z = shadow_gather(m, cube, base);
    vec4 lit = vec4(greaterThanEqual(z, vec4(expected)));
    vec2 f = clamp(t - 0.5 - base, 0.0, 1.0);
    return mix(mix(lit.w, lit.z, f.x), mix(lit.x, lit.y, f.x), f.y);
}

// Blocker depths within `radius` texels of t: (sum, count), over a 3 x 3 grid of gathers.
vec2 shadow_blockers(ShadowMap m, bool cube, vec2 t, vec2 radius, float dR, vec2 grad, float bias) {
    vec2 found = vec2(0.0);
    float size = m.info.x;
    for (int j = 0; j < 3; ++j) {
        for (int i = 0; i < 3; ++i) {
            vec2 o = vec2(i, j) - 1.0;
            vec2 tt = t + o * radius;
            vec2 base = clamp(floor(tt - 0.5), vec2(0.0), vec2(size - 2.0));
            vec4 z = shadow_gather(m, cube, base);
            float expected = dR + dot(grad, o * radius) - bias;
            vec4 blocked = vec4(lessThan(z, vec4(expected)));
            found += vec2(dot(blocked, z), dot(blocked, vec4(1.0)));
        }
    }
    return found;
}

// (lit fraction, caster-to-receiver distance) of P in one map.
vec2 shadow_in_map(ShadowLight s, ShadowMap m, bool cube, vec3 P, vec3 N, vec3 origin, vec3 dir) {
    bool ortho = m.info.z > 0.5;
    vec3 w = ortho ? dir : normalize(P - origin);  // the light's ray at P
    // a texel's world size at P: perspective texels grow with the depth along the map's axis
    // (forward = up x right), so a plane facing the light gets the same kernel everywhere
    float texel = ortho ? m.info.y
                        : m.info.y * max(dot(P - origin, cross(m.up_scale.xyz, m.right_layer.xyz)), 1e-6);
    float n_w = dot(N, w);
    float sin_t = sqrt(clamp(1.0 - n_w * n_w, 0.0, 1.0));
    vec3 Q = P + N * (SHADOW_NORMAL_OFFSET * texel * sin_t * (n_w <= 0.0 ? 1.0 : -1.0));
    vec4 clip = m.view_projection * vec4(Q, 1.0);
    if (clip.w <= 0.0) return vec2(1.0, 0.0);
    vec2 ndc = clip.xy / clip.w;
    if (any(greaterThan(abs(ndc), vec2(1.0)))) return vec2(1.0, 0.0);
    float size = m.info.x;
    vec2 t = (ndc * 0.5 + 0.5) * size;
    float dR = ortho ? dot(Q, dir) : length(Q - origin);
    // the receiver's plane: depth change per texel along the map's axes (receiver-plane bias)
    vec3 u = m.right_layer.xyz, v = m.up_scale.xyz;
    if (!ortho) {
        u = normalize(u - w * dot(u, w));
        v = normalize(cross(w, u)) * sign(dot(cross(w, u), v));
    }
    float facing = min(n_w, -0.1);  // light arrives against the normal (n.w < 0)
    vec2 grad = clamp(-vec2(dot(N, u), dot(N, v)) / facing, -SHADOW_MAX_SLOPE, SHADOW_MAX_SLOPE) * texel;
    float bias = SHADOW_DEPTH_BIAS * texel + 0.5 * (abs(grad.x) + abs(grad.y));
    // blocker search: as far as the light's size lets a caster reach
    vec2 light_texels = ortho ? s.size.xy * m.info.w / texel : s.size.xy / texel;
    vec2 search = clamp(light_texels, vec2(1.0), vec2(SHADOW_MAX_FILTER));
    vec2 found = shadow_blockers(m, cube, t, search, dR, grad, bias);
    if (found.y <= 0.0) return vec2(1.0, 0.0);
    float dB = found.x / found.y;
    // every texel of the search blocked, and the kernel within it: the umbra
    bool umbra = found.y >= 36.0;
    float gap = max(dR - dB, 0.0);
    // the penumbra: similar triangles from the light's size through the blockers' depth
    vec2 penumbra = ortho ? s.size.xy * gap / texel : s.size.xy * gap / max(dB, 1e-6) / texel;
    vec2 radius = clamp(penumbra, vec2(SHADOW_MIN_FILTER), vec2(SHADOW_MAX_FILTER));
    if (umbra && all(lessThanEqual(radius, search))) return vec2(0.0, gap);
    float lit = 0.0, weight = 0.0;
    bool round_light = s.maps.w > 0.5;
#ifdef QUALITY_REFERENCE
    const int taps = 5;
#else
    // taps per side as the kernel is wide: no more than a texel apart (each tap is a bilinear
    // 2 x 2 gather), 5 from a radius of 2 texels on, as the reference always takes
    int taps = clamp(int(ceil(2.0 * max(radius.x, radius.y))), 2, 5);
#endif
    for (int j = 0; j < taps; ++j) {
        for (int i = 0; i < taps; ++i) {
            vec2 o = (vec2(i, j) + 0.5) * (2.0 / float(taps)) - 1.0;
            if (round_light && dot(o, o) > 1.0) continue;
            vec2 offset = o * radius;
            lit += shadow_tap(m, cube, t + offset, dR + dot(grad, offset) - bias);
            weight += 1.0;
        }
    }
    return vec2(lit / weight, gap);
}

// The faces' axes (usdrender/gpu/shadow_plan.py CUBE_FACES: forward, up; right = forward x up)
const vec3 CUBE_FORWARD[6] = vec3[6](vec3(1, 0, 0), vec3(-1, 0, 0), vec3(0, 1, 0), vec3(0, -1, 0),
                                     vec3(0, 0, 1), vec3(0, 0, -1));
const vec3 CUBE_UP[6] = vec3[6](vec3(0, 1, 0), vec3(0, 1, 0), vec3(0, 0, -1), vec3(0, 0, 1),
                                vec3(0, 1, 0), vec3(0, 1, 0));

// Face `face` of the cube whose first face's record is `m`, built here rather than read: the
// faces share size, texel, scale and projection, so every pixel reads the same record (one
// load for all lanes) instead of the record of its own face (a load per lane); the matrix is
// the one shadow_plan.py makes, perspective(tan, near, far) @ look(origin, forward, right, up).
ShadowMap cube_face_map(ShadowMap m, int face, vec3 origin) {
    vec3 f = CUBE_FORWARD[face], up = CUBE_UP[face], right = cross(f, up);
    float s = 1.0 / m.linear.z;
    // reversed Z: clip z = (near / (far - near)) z_view + far near / (far - near)
    float a = m.linear.y, b = m.linear.x;
    vec4 r0 = s * vec4(right, -dot(right, origin));
    vec4 r1 = s * vec4(up, -dot(up, origin));
    vec4 r3 = vec4(f, -dot(f, origin));
    vec4 r2 = a * vec4(-f, dot(f, origin)) + vec4(0.0, 0.0, 0.0, b);
    m.view_projection = transpose(mat4(r0, r1, r2, r3));
    m.right_layer = vec4(right, m.right_layer.w + float(face));
    m.up_scale.xyz = up;
    return m;
}

int cube_face(vec3 d) {
    vec3 a = abs(d);
    if (a.x >= a.y && a.x >= a.z) return d.x >= 0.0 ? 0 : 1;
    if (a.y >= a.z) return d.y >= 0.0 ? 2 : 3;
    return d.z >= 0.0 ? 4 : 5;
}

// (lit fraction, caster distance) of P for a shadowed light: its cascade (blended into the
// next near a cascade's edge), its perspective map or its cube face.
vec2 shadow_visibility(ShadowLight s, vec3 P, vec3 N, vec3 origin, vec3 dir) {
    int first = int(s.maps.x), count = int(s.maps.y), kind = int(s.maps.z);
    if (kind == 2) {
        int face = cube_face(P - origin);
        return shadow_in_map(s, cube_face_map(shadow_maps[first], face, origin), true, P, N, origin, dir);
    }
    if (kind == 1) return shadow_in_map(s, shadow_maps[first], false, P, N, origin, dir);
    for (int i = 0; i < count; ++i) {
        ShadowMap m = shadow_maps[first + i];
        vec4 clip = m.view_projection * vec4(P, 1.0);
        float edge = max(abs(clip.x), abs(clip.y));
        float limit = max(1.0 - (SHADOW_MAX_FILTER + 2.0) * 2.0 / m.info.x, 0.5);
        if (edge > limit) continue;
        vec2 here = shadow_in_map(s, m, false, P, N, origin, dir);
        float blend = (edge - (limit - SHADOW_CASCADE_BLEND)) / SHADOW_CASCADE_BLEND;
        if (blend > 0.0 && i + 1 < count) {
            vec2 next = shadow_in_map(s, shadow_maps[first + i + 1], false, P, N, origin, dir);
            return mix(here, next, clamp(blend, 0.0, 1.0));
        }
        return here;
    }
    return vec2(1.0, 0.0);
}

// The lit fraction of P for ShadowLight `record`, with shadow:distance and shadow:falloff
// fading the shadow with the distance from its caster to P (UsdLux ShadowAPI).
float shadow_lit(int record, vec3 P, vec3 N, vec3 origin, vec3 dir) {
    ShadowLight s = shadow_lights[record];
    vec2 vis = shadow_visibility(s, P, N, origin, dir);
    float strength = 1.0;
    float max_distance = s.falloff.x, zone = s.falloff.y;
    if (max_distance > 0.0) {
        if (zone > 0.0) {
            float fade = clamp((max_distance - vis.y) / min(zone, max_distance), 0.0, 1.0);
            strength = pow(fade, s.falloff.z);
        } else {
            strength = vis.y <= max_distance ? 1.0 : 0.0;
        }
    }
    return 1.0 - (1.0 - vis.x) * strength;
}

// What multiplies a shadowed light's contribution at P: shadow:color where it is hidden,
// white where lit.
vec3 light_shadow(int index, vec3 P, vec3 N, vec3 origin, vec3 dir) {
    int record = int(light_details[index].weights.w);
    return mix(shadow_lights[record].color.rgb, vec3(1.0), shadow_lit(record, P, N, origin, dir));
}
