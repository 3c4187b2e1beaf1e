// The dome's visibility (usdrender/gpu/dome_visibility.py, docs/lights.md "Occlusion"): the
// scene's depth seen orthographically from a fixed set of directions over the sky, each with
// a weight (their density and the dome's luminance: Σ wᵢ f(dᵢ) estimates the luminance-
// weighted integral of f). DOME_OCCLUSION 1 looks the maps up per pixel; 2 reads what the
// dome_occlusion pass resolved from them at a reduced resolution (common/dome_resolved.glsl);
// 0 (nothing wired) compiles it out: every fraction 1.
#ifndef DOME_OCCLUSION
#define DOME_OCCLUSION 0
#endif
// included whatever the mode (an include is expanded once, whatever #if it sits in)
#include "common/dome_resolved.glsl"
#include "common/noise.glsl"
#include "common/colour.glsl"
// the pixel the jitter's noise follows (a compute shader defines its own)
#ifndef DOME_PIXEL
#define DOME_PIXEL gl_FragCoord.xy
#endif

#if DOME_OCCLUSION == 1
struct DomeDirection {
    vec4 map_x;      // world to the map's x, y and window depth (orthographic, reversed Z):
    vec4 map_y;      //   dot(row, vec4(P, 1)) for each
    vec4 map_depth;
    vec4 direction;  // xyz: toward the sky (world), w: weight
    vec4 info;       // x: texel (world), y: window depth per world unit along the light,
                     // z, w: the sky's red and blue there over its luminance
    vec4 casters;    // the outline of the casters the map holds (its x, y min and max)
};
// a uniform block, not a storage buffer: every pixel reads the same record in turn, which
// llvmpipe loads once for all its lanes. Records (and layers) [0, count) are the first
// cascade's, [count, 2 count) the far one's where there are two (u_dome_cascades).
const int MAX_DOME_DIRECTIONS = 256;  // DomeOcclusionSettings.directions' bound
layout(std140, binding = BINDING_DOME_DIRECTIONS) uniform DomeDirections {
    DomeDirection dome_directions[2 * MAX_DOME_DIRECTIONS];
};
uniform bool u_dome_occlusion;
uniform int u_dome_direction_count;
uniform int u_dome_cascades;  // 1, or 2: a near cascade first, then the far one
uniform float u_dome_lobe_limit;  // the sharpest reflection kernel the directions resolve
uniform sampler2DArray u_dome_visibility_maps;  // layer i: direction i

const float DOME_NORMAL_OFFSET = 1.5;  // texels along the normal at grazing directions
const float DOME_DEPTH_BIAS = 0.25;    // texels, plus DOME_SLOPE_BIAS x the receiver's slope
const float DOME_SLOPE_BIAS = 0.25;    //   (each tap is compared with the receiver's plane)
const float DOME_HEIGHT_BIAS = 1.5;    // texels (and the slope): where the softening's heights start
const float DOME_MAX_SLOPE = 8.0;
// texels: the blocker height a lit point's search reaches, and the farthest blocker a shadowed
// point's penumbra widens with (the search cannot see a floor below a point, so for a blocker
// farther than that the cone's lit part was not balanced by a shadowed part: the floor, far
// along the directions just below the horizon, left a sphere's lower half open)
const float DOME_SEARCH_HEIGHT = 24.0;
uniform float u_dome_cone_tan;  // tan of the half-angle of the cone each direction stands for

// Lit fraction, bilinearly weighted, of the 2 x 2 texels around map point t (texels) for a
// receiver at window depth ``depth`` there (reversed Z: a texel is lit where no caster is
// nearer the light, i.e. its depth is not larger), and in ``height`` the blocker's height above
// it (window depth), 0 where none. Each texel is compared with the receiver's plane at its
// centre (``slope``: the plane's window depth per texel along the map's x and y), so a
// receiver does not shadow itself and the constant bias can stay small: a slope-scaled bias
// large enough for the farthest tap let the floor under a sphere's lower half through.
float dome_taps_lit(int layer, vec2 t, float size, float depth, vec2 slope, float lift,
                    out float height) {
    vec2 base = clamp(floor(t - 0.5), vec2(0.0), vec2(size - 2.0));
    vec4 z = textureGather(u_dome_visibility_maps, vec3((base + 1.0) / size, float(layer)));
    // textureGather's order: (0, 1), (1, 1), (1, 0), (0, 0) from base
    vec2 at = base + 0.5 - t;
    vec4 plane = depth + vec4(dot(slope, at + vec2(0.0, 1.0)), dot(slope, at + vec2(1.0, 1.0)),
                              dot(slope, at + vec2(1.0, 0.0)), dot(slope, at));
    vec4 lit = vec4(lessThanEqual(z, plane));
    vec4 above = max(z - plane - lift, vec4(0.0));
    height = max(max(above.x, above.y), max(above.z, above.w));
    vec2 f = clamp(t - 0.5 - base, 0.0, 1.0);
    return mix(mix(lit.w, lit.z, f.x), mix(lit.x, lit.y, f.x), f.y);
}

// The window depth per texel, along the map's x and y, of the plane through a receiver with
// normal N (n_w = N.d), as steep as DOME_MAX_SLOPE at most: a texel's step across the map,
// t ê (ê = map_x.xyz / |map_x.xyz|, |map_x.xyz| = 2 / (t size)), rises along the plane by
// −t (ê.N) / n_w along d, whose window depth per world unit is map_depth.d.
vec2 dome_plane_slope(DomeDirection d, vec3 N, float n_w, float size) {
    float texel = d.info.x;
    float rise = -dot(d.map_depth.xyz, d.direction.xyz) * (0.5 * texel * texel * size) / n_w;
    vec2 slope = rise * vec2(dot(d.map_x.xyz, N), dot(d.map_y.xyz, N));
    float limit = DOME_MAX_SLOPE * texel * d.info.y;
    return clamp(slope, vec2(-limit), vec2(limit));
}


// Lit fraction of P toward direction i (n_w = N.d > 0), softened over the cone of directions
// the map stands for (percentage-closer soft shadows with one blocker tap and one filter tap):
// - the 2 x 2 taps at P: where a blocker is above P (height h, at most DOME_SEARCH_HEIGHT
//   texels), the cone's footprint at its height is the disk of radius c = h tan(cone), and
//   the lit fraction of a point jittered over that disk estimates the cone's;
// - where P is lit, a point jittered over a search disk of radius s (a blocker
//   DOME_SEARCH_HEIGHT texels up): a blocker found there at height h, within its own footprint
//   c = h tan(cone) of P, hides the fraction (s / c)² of the cone it stands for (the disk
//   sampled against the footprint's area; at most all of it).
// The jittered point moves along the receiver's plane, so its depth is the plane's there.
// -1 where P lies outside the map's ``reach`` (in its normalized coordinates).
float dome_direction_lit(DomeDirection d, int layer, vec3 P, vec3 N, float n_w, float reach) {
    float texel = d.info.x;
    float sin_t = sqrt(clamp(1.0 - n_w * n_w, 0.0, 1.0));
    vec4 Q = vec4(P + N * (DOME_NORMAL_OFFSET * texel * sin_t), 1.0);
    vec2 ndc = vec2(dot(d.map_x, Q), dot(d.map_y, Q));
    if (any(greaterThan(abs(ndc), vec2(reach)))) return -1.0;
    float size = float(textureSize(u_dome_visibility_maps, 0).x);
    // every tap (the jittered one within the search's disk, each 2 x 2 texels) beyond the
    // casters' outline reads the cleared far plane: lit, without a fetch
    float margin = (u_dome_cone_tan * DOME_SEARCH_HEIGHT + 2.0) * 2.0 / size;
    if (any(lessThan(ndc, d.casters.xy - margin)) || any(greaterThan(ndc, d.casters.zw + margin)))
        return 1.0;
    float bias = texel * (DOME_DEPTH_BIAS + DOME_SLOPE_BIAS * min(sin_t / n_w, DOME_MAX_SLOPE)) * d.info.y;
    float depth = dot(d.map_depth, Q) + bias;
    vec2 slope = dome_plane_slope(d, N, n_w, size);
    // the softening's heights start above the shadow maps' bias (1.5 texels and the slope), as
    // it was fitted to the hemisphere integral with (from the receiver, the plane beside a
    // sphere reads 0.04 more open than the integral)
    float lift = max(0.0, texel * (DOME_HEIGHT_BIAS + min(sin_t / n_w, DOME_MAX_SLOPE)) * d.info.y - bias);
    float height;  // window depth
    float centre = dome_taps_lit(layer, (ndc * 0.5 + 0.5) * size, size, depth, slope, lift, height);
    // at grazing directions the receiver's plane rises faster than the bias covers: hard
    if (sin_t > DOME_MAX_SLOPE * n_w) return centre;
    bool blocked = centre < 1.0;
    // world units: the disk the jittered tap covers
    float search = DOME_SEARCH_HEIGHT * texel;
    float radius = u_dome_cone_tan * (blocked ? min(height / d.info.y, search) : search);
    vec2 shift = float(layer) * vec2(5.588, 3.131);
    float angle = 6.2831853 * interleaved_gradient_noise(DOME_PIXEL + shift);
    float u = interleaved_gradient_noise(DOME_PIXEL.yx + float(layer) * vec2(2.237, 7.713));
    float r = radius * sqrt(u);
    // an offset across the map (map_x and map_y's world directions are orthogonal to d)
    vec3 across = normalize(cos(angle) * d.map_x.xyz + sin(angle) * d.map_y.xyz) * r;
    // along the receiver's plane: back toward the light by the plane's rise over the offset
    vec3 along = across - d.direction.xyz * (dot(across, N) / n_w);
    vec4 J = vec4(Q.xyz + along, 1.0);
    vec2 jittered = vec2(dot(d.map_x, J), dot(d.map_y, J));
    float found;
    float soft = dome_taps_lit(layer, (jittered * 0.5 + 0.5) * size, size, dot(d.map_depth, J) + bias, slope, lift, found);
    if (blocked) return soft;
    float footprint = u_dome_cone_tan * found / d.info.y;
    if (soft >= 1.0 || r > footprint) return 1.0;
    float share = radius / max(footprint, 1e-6);
    return 1.0 - min(1.0, (1.0 - soft) * share * share);
}

// Whether the ray from P along R leaves the scene, marched through map ``d`` (one where P is
// lit): a point of the ray behind the map's surface (farther from the light than what the map
// saw there, by more than the bias) is inside or beneath a caster. Geometric steps from two
// texels to the map's width; out of the map the ray is taken as free. 0 or 1.
const int DOME_RAY_STEPS = 12;
float dome_ray_lit(DomeDirection d, int layer, vec3 P, vec3 N, vec3 R) {
    float texel = d.info.x;
    float size = float(textureSize(u_dome_visibility_maps, 0).x);
    float step_ratio = pow(0.5 * size, 1.0 / float(DOME_RAY_STEPS - 1));
    vec3 origin = P + N * (DOME_NORMAL_OFFSET * texel);
    float bias = DOME_DEPTH_BIAS * 2.0 * texel * d.info.y;
    float t = 2.0 * texel;
    for (int k = 0; k < DOME_RAY_STEPS; ++k, t *= step_ratio) {
        vec4 X = vec4(origin + R * t, 1.0);
        vec2 ndc = vec2(dot(d.map_x, X), dot(d.map_y, X));
        if (any(greaterThan(abs(ndc), vec2(1.0)))) return 1.0;
        ivec2 texel_at = clamp(ivec2((ndc * 0.5 + 0.5) * size), ivec2(0), ivec2(size - 1.0));
        float caster = texelFetch(u_dome_visibility_maps, ivec3(texel_at, layer), 0).r;
        // reversed Z: larger is nearer the light
        if (caster > dot(d.map_depth, X) + bias) return 0.0;
    }
    return 1.0;
}

// The sky's RGB over its luminance toward direction d (green from the luminance being 1).
vec3 dome_direction_colour(DomeDirection d) {
    return vec3(d.info.z, (1.0 - REC709_LUMA.r * d.info.z - REC709_LUMA.b * d.info.w) / REC709_LUMA.g, d.info.w);
}

// (diffuse R, G, B, specular) visibility of the dome at P with normal N: the unoccluded
// fraction, per channel, of Σ wᵢ cᵢ max(0, N.dᵢ) (the irradiance, cᵢ the sky's colour over its
// luminance toward dᵢ: the part of the sky hidden has its own colour, a floor hides a beige
// ground and leaves a blue sky) and of Σ wᵢ max(0, N.dᵢ) exp(κ (R.dᵢ − 1)) (a kernel around
// the reflection R as wide as the GGX lobe, α = roughness², κ = 1 / (2 α²), but never narrower
// than the directions resolve).
vec4 dome_visibility(vec3 P, vec3 N, vec3 R, float roughness) {
    if (!u_dome_occlusion) return vec4(1.0);
    float alpha = roughness * roughness;
    float kappa = min(0.5 / max(alpha * alpha, 1e-6), u_dome_lobe_limit);
    vec3 diffuse_visible = vec3(0.0), diffuse_total = vec3(0.0);
    vec3 sums = vec3(0.0);  // diffuse total (luminance), specular visible, specular total
    int ray_layer = -1;  // the map the reflection ray is marched in: P lit there, nearest R
    float ray_cos = -2.0;
    for (int i = 0; i < u_dome_direction_count; ++i) {
        DomeDirection d = dome_directions[i];
        float n_w = dot(N, d.direction.xyz);
        if (n_w <= 0.0) continue;
        // the near cascade where P is inside it (short of its edge, which the jittered taps
        // would cross), else the far one; lit outside both
        int layer = i;
        float v = dome_direction_lit(d, i, P, N, n_w, u_dome_cascades > 1 ? 0.9 : 1.0);
        if (v < 0.0 && u_dome_cascades > 1) {
            layer = i + u_dome_direction_count;
            v = dome_direction_lit(dome_directions[layer], layer, P, N, n_w, 1.0);
        }
        float r_w = dot(d.direction.xyz, R);
        if (v > 0.5 && r_w > ray_cos) {
            ray_cos = r_w;
            ray_layer = layer;
        }
        if (v < 0.0) v = 1.0;
        vec2 weight = d.direction.w * n_w * vec2(1.0, exp(kappa * (r_w - 1.0)));
        vec3 coloured = weight.x * dome_direction_colour(d);
        diffuse_visible += coloured * v;
        diffuse_total += coloured;
        sums += vec3(weight.x, weight.y * v, weight.y);
    }
    if (sums.x <= 0.0) return vec4(1.0);
    vec3 diffuse_rgb = mix(vec3(1.0), diffuse_visible / max(diffuse_total, vec3(1e-30)),
                           greaterThan(diffuse_total, vec3(0.0)));
    // the luminance's: Σ wᵢ cᵢ has a luminance of Σ wᵢ
    float diffuse = dot(diffuse_visible, REC709_LUMA) / sums.x;
    // where the kernel reaches no direction, the diffuse fraction stands in
    const float KERNEL_FLOOR = 1e-4;
    float specular = (sums.y + KERNEL_FLOOR * sums.x * diffuse) / max(sums.z + KERNEL_FLOOR * sums.x, 1e-20);
    // a lobe narrower than the directions resolve: its own ray decides, by the share of the
    // lobe the kernel cannot follow (all of a mirror's, a third at roughness 0.5 for 32)
    float sharp = clamp(1.0 - u_dome_lobe_limit * 2.0 * alpha * alpha, 0.0, 1.0);
    if (sharp > 0.0 && ray_layer >= 0 && ray_cos > 0.0)
        specular = mix(specular, specular * dome_ray_lit(dome_directions[ray_layer], ray_layer, P, N, R), sharp);
    return vec4(diffuse_rgb, specular);
}
#elif DOME_OCCLUSION == 0
vec4 dome_visibility(vec3 P, vec3 N, vec3 R, float roughness) { return vec4(1.0); }
#endif
