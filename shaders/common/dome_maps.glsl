// The dome's visibility maps (usdrender/gpu/dome_visibility.py, docs/lights.md "Occlusion"):
// the scene's depth seen orthographically from a fixed set of directions over the sky, each
// with a weight (their density and the dome's luminance: Σ wᵢ f(dᵢ) estimates the luminance-
// weighted integral of f), and their lookups: a direction's soft lit fraction at a point
// (common/dome_visibility.glsl sums them) and the reflection ray of a sharp lobe marched
// through them, which both the per-pixel lookups and the resolved visibility
// (common/dome_resolved.glsl) take per pixel. Compiled where DOME_OCCLUSION is 1 or 2.
#ifndef DOME_OCCLUSION
#define DOME_OCCLUSION 0
#endif
#include "common/noise.glsl"
#include "common/colour.glsl"
// the pixel the jitter's noise follows (a compute shader defines its own)
#ifndef DOME_PIXEL
#define DOME_PIXEL gl_FragCoord.xy
#endif
// the radiance a sharp lobe's reflection ray met where the sky was hidden, set by every
// dome_visibility (0 where none, or where the maps carry no radiance)
vec3 dome_reflected_occluder = vec3(0.0);

#if DOME_OCCLUSION >= 1
struct DomeDirection {
    vec4 map_x;      // world to the map's x, y and window depth (orthographic, reversed Z):
    vec4 map_y;      //   dot(row, vec4(P, 1)) for each
    vec4 map_depth;
    vec4 direction;  // xyz: toward the sky (world), w: weight
    vec4 info;       // x: texel (world), y: window depth per world unit along the light,
                     // z, w: the sky's red and blue there over its luminance
    vec4 casters;    // the outline of the casters the map holds (its x, y min and max)
    vec4 share;      // x: the direction's share of the sphere in the weights' units (weight =
                     // share x the sky's luminance there), for the occluders' radiance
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
// the occluders' radiance (shaders/dome_radiance.comp), where the maps carry it
uniform bool u_dome_bounce;
uniform sampler2DArray u_dome_radiance_maps;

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

// A receiver as direction d's map sees it: the point offset along its normal (Q), where it
// falls on the map (ndc, and in texels ``at``), its biased window depth, its plane's slope, and
// where the softening's heights start (``lift``).
struct DomeReceiver {
    vec4 Q;
    vec2 ndc;
    vec2 at;
    float size;
    float sin_t;
    float bias;
    float depth;
    vec2 slope;
    float lift;
};

// P seen by map ``d`` (n_w = N.d > 0): -1 where it lies outside the map's ``reach`` (in its
// normalized coordinates), 1 where every tap of a lookup (the jittered one within the search's
// disk, each 2 x 2 texels) falls beyond the casters' outline (the cleared far plane: lit,
// without a fetch), else 0 and the receiver. ``strict``: neither the normal offset nor the
// slope's bias (the receiver's plane alone keeps it from shadowing itself), for the reflection
// ray's choice of map: at a grazing direction they reach texels below a surface, and a ball's
// rim a few centimetres above a floor then read lit in a map seen from under the floor.
float dome_receiver(DomeDirection d, vec3 P, vec3 N, float n_w, float reach, bool strict,
                    out DomeReceiver r) {
    float texel = d.info.x;
    r.sin_t = sqrt(clamp(1.0 - n_w * n_w, 0.0, 1.0));
    r.Q = vec4(P + N * (strict ? 0.0 : DOME_NORMAL_OFFSET * texel * r.sin_t), 1.0);
    r.ndc = vec2(dot(d.map_x, r.Q), dot(d.map_y, r.Q));
    if (any(greaterThan(abs(r.ndc), vec2(reach)))) return -1.0;
    r.size = float(textureSize(u_dome_visibility_maps, 0).x);
    float margin = (u_dome_cone_tan * DOME_SEARCH_HEIGHT + 2.0) * 2.0 / r.size;
    if (any(lessThan(r.ndc, d.casters.xy - margin)) || any(greaterThan(r.ndc, d.casters.zw + margin)))
        return 1.0;
    r.at = (r.ndc * 0.5 + 0.5) * r.size;
    float slope_bias = strict ? 0.0 : DOME_SLOPE_BIAS * min(r.sin_t / n_w, DOME_MAX_SLOPE);
    r.bias = texel * (DOME_DEPTH_BIAS + slope_bias) * d.info.y;
    r.depth = dot(d.map_depth, r.Q) + r.bias;
    r.slope = dome_plane_slope(d, N, n_w, r.size);
    // the softening's heights start above the shadow maps' bias (1.5 texels and the slope), as
    // it was fitted to the hemisphere integral with (from the receiver, the plane beside a
    // sphere reads 0.04 more open than the integral)
    r.lift = max(0.0, texel * (DOME_HEIGHT_BIAS + min(r.sin_t / n_w, DOME_MAX_SLOPE)) * d.info.y - r.bias);
    return 0.0;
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
// -1 where P lies outside the map's ``reach`` (in its normalized coordinates). ``ndc``: where
// P falls on the map.
float dome_direction_lit(DomeDirection d, int layer, vec3 P, vec3 N, float n_w, float reach,
                         out vec2 ndc) {
    DomeReceiver rc;
    float outside = dome_receiver(d, P, N, n_w, reach, false, rc);
    ndc = rc.ndc;
    if (outside != 0.0) return outside;
    float texel = d.info.x;
    float height;  // window depth
    float centre = dome_taps_lit(layer, rc.at, rc.size, rc.depth, rc.slope, rc.lift, height);
    // at grazing directions the receiver's plane rises faster than the bias covers: hard
    if (rc.sin_t > DOME_MAX_SLOPE * n_w) return centre;
    bool blocked = centre < 1.0;
    // world units: the disk the jittered tap covers
    float search = DOME_SEARCH_HEIGHT * texel;
    float radius = u_dome_cone_tan * (blocked ? min(height / d.info.y, search) : search);
    // a shadowed point's jitter moves along its plane, toward the light by up to its slope
    // times the radius: never past half the blocker's height (on a curved receiver the plane
    // rose through the blocker: a sphere's underside read the floor below it as open)
    if (blocked) radius = min(radius, 0.5 * (height / d.info.y) * n_w / max(rc.sin_t, 1e-4));
    vec2 shift = float(layer) * vec2(5.588, 3.131);
    float angle = 6.2831853 * interleaved_gradient_noise(DOME_PIXEL + shift);
    float u = interleaved_gradient_noise(DOME_PIXEL.yx + float(layer) * vec2(2.237, 7.713));
    float r = radius * sqrt(u);
    // an offset across the map (map_x and map_y's world directions are orthogonal to d)
    vec3 across = normalize(cos(angle) * d.map_x.xyz + sin(angle) * d.map_y.xyz) * r;
    // along the receiver's plane: back toward the light by the plane's rise over the offset
    vec3 along = across - d.direction.xyz * (dot(across, N) / n_w);
    vec4 J = vec4(rc.Q.xyz + along, 1.0);
    vec2 jittered = vec2(dot(d.map_x, J), dot(d.map_y, J));
    float found;
    float soft = dome_taps_lit(layer, (jittered * 0.5 + 0.5) * rc.size, rc.size,
                               dot(d.map_depth, J) + rc.bias, rc.slope, rc.lift, found);
    if (blocked) return soft;
    float footprint = u_dome_cone_tan * found / d.info.y;
    if (soft >= 1.0 || r > footprint) return 1.0;
    float share = radius / max(footprint, 1e-6);
    return 1.0 - min(1.0, (1.0 - soft) * share * share);
}

// The cascade P is looked up in for direction i (n_w = N.dᵢ > 0): the near one where P is
// inside it (short of its edge, which the jittered taps would cross), else the far one.
// Returns the soft lit fraction there (1 outside both), and in ``hidden`` the radiance of what
// hides the rest (shaders/dome_radiance.comp's, in the environment's units; 0 without it).
float dome_direction_visible(int i, vec3 P, vec3 N, float n_w, out vec3 hidden) {
    int layer = i;
    vec2 ndc;
    float v = dome_direction_lit(dome_directions[i], i, P, N, n_w, u_dome_cascades > 1 ? 0.9 : 1.0, ndc);
    if (v < 0.0 && u_dome_cascades > 1) {
        layer = i + u_dome_direction_count;
        v = dome_direction_lit(dome_directions[layer], layer, P, N, n_w, 1.0, ndc);
    }
    hidden = vec3(0.0);
    if (v < 0.0) return 1.0;
    if (u_dome_bounce && v < 1.0) {
        float size = float(textureSize(u_dome_radiance_maps, 0).x);
        ivec2 at = clamp(ivec2((ndc * 0.5 + 0.5) * size), ivec2(0), ivec2(size - 1.0));
        hidden = texelFetch(u_dome_radiance_maps, ivec3(at, layer), 0).rgb;
    }
    return v;
}

// Whether P is lit toward direction i by the 2 x 2 taps at it alone, strictly (no softening,
// no normal offset: the reflection ray's choice of map), in the cascade
// dome_direction_visible would take.
bool dome_direction_open(int i, vec3 P, vec3 N, float n_w, out int layer) {
    DomeReceiver rc;
    layer = i;
    float outside = dome_receiver(dome_directions[i], P, N, n_w, u_dome_cascades > 1 ? 0.9 : 1.0, true, rc);
    if (outside < 0.0 && u_dome_cascades > 1) {
        layer = i + u_dome_direction_count;
        outside = dome_receiver(dome_directions[layer], P, N, n_w, 1.0, true, rc);
    }
    if (outside != 0.0) return true;
    float height;
    return dome_taps_lit(layer, rc.at, rc.size, rc.depth, rc.slope, rc.lift, height) > 0.5;
}

// The visible fraction of a cone around the ray from P along R (half-angle tangent
// ``spread``), marched through map ``layer`` (one where P is lit) and on through the far map
// of the same direction where there are two cascades: a point of the ray behind the map's
// surface by Δ (world units along the map's direction, beyond the bias) is inside or beneath a
// caster; the cone's radius there, r, is t·spread but never more than the ray's height above
// P's own plane (the lobe's part below it is the BRDF's, not a caster's), and the step sees
// clamp(1/2 − Δ / 2r) of it (hard for a mirror). Geometric steps from two texels to the map's
// width in each; out of the map the ray is taken as free.
// ``met``: the point of the ray where it was hidden most (P where it was not).
const int DOME_RAY_STEPS = 12;
float dome_ray_lit(int layer, vec3 P, vec3 N, vec3 R, float spread, out vec3 met) {
    float visible = 1.0;
    met = P;
    float t = 0.0;  // where the march goes on in the far map
    float rise = max(dot(R, N), 0.0);
    vec3 origin = P + N * (DOME_NORMAL_OFFSET * dome_directions[layer].info.x);
    float offset = DOME_NORMAL_OFFSET * dome_directions[layer].info.x;
    float size = float(textureSize(u_dome_visibility_maps, 0).x);
    for (int cascade = 0; cascade < 2; ++cascade) {
        DomeDirection d = dome_directions[layer];
        float texel = d.info.x;
        float bias = DOME_DEPTH_BIAS * 2.0 * texel;
        float first = max(t, 2.0 * texel), last = size * texel;
        float step_ratio = pow(max(last / first, 1.0), 1.0 / float(DOME_RAY_STEPS - 1));
        float s = first;
        float last_behind = -1.0;
        for (int k = 0; k < DOME_RAY_STEPS; ++k, s *= step_ratio) {
            vec4 X = vec4(origin + R * s, 1.0);
            vec2 ndc = vec2(dot(d.map_x, X), dot(d.map_y, X));
            t = s;
            if (any(greaterThan(abs(ndc), vec2(1.0)))) break;
            // the map's depth bilinearly between its texels: the nearest one stepped a glossy
            // reflection's horizon along the texels' rows
            vec2 tc = (ndc * 0.5 + 0.5) * size - 0.5;
            vec2 base = clamp(floor(tc), vec2(0.0), vec2(size - 2.0));
            vec2 f = clamp(tc - base, 0.0, 1.0);
            vec4 z = textureGather(u_dome_visibility_maps, vec3((base + 1.0) / size, float(layer)));
            // textureGather's order: (0, 1), (1, 1), (1, 0), (0, 0) from base
            float caster = mix(mix(z.w, z.z, f.x), mix(z.x, z.y, f.x), f.y);
            // reversed Z: larger is nearer the light
            float behind = (caster - dot(d.map_depth, X)) / d.info.y - bias;
            float radius = max(min(s * spread, offset + s * rise), 1e-3 * texel);
            float here = clamp(0.5 - 0.5 * behind / radius, 0.0, 1.0);
            if (here < visible) {
                visible = here;
                // where the ray crossed the surface, between this step and the last (the steps'
                // own points drew a floor's reflection in patches, one per step)
                float before = s / step_ratio;
                float cross = behind > 0.0 && last_behind < 0.0 && k > 0
                            ? mix(before, s, last_behind / (last_behind - behind)) : s;
                met = origin + R * cross;
            }
            last_behind = behind;
            if (visible <= 0.0) return 0.0;
        }
        if (layer >= u_dome_direction_count || u_dome_cascades < 2) break;
        layer += u_dome_direction_count;
    }
    return visible;
}

// The occluders' radiance at X in the maps of direction i (the near cascade's where X is in
// it): that of the first face turned away from dᵢ seen from its sky (shaders/dome_faces.frag),
// which for dᵢ nearest a ray's R is the face the ray meets at X (a floor's top, under a
// mirror ball's reflection), and in a whether a face is there (both bilinear); beyond the
// map, its nearest edge texel.
vec4 dome_radiance_toward(int i, vec3 X) {
    vec4 Q = vec4(X, 1.0);
    int layer = i;
    vec2 ndc = vec2(dot(dome_directions[i].map_x, Q), dot(dome_directions[i].map_y, Q));
    if (u_dome_cascades > 1 && any(greaterThan(abs(ndc), vec2(1.0)))) {
        layer = i + u_dome_direction_count;
        ndc = vec2(dot(dome_directions[layer].map_x, Q), dot(dome_directions[layer].map_y, Q));
    }
    // bilinear (the layers are a quarter of the maps' texels: the nearest one drew a glossy
    // reflection of the floor in blocks); beyond the far map's edge (past what the camera sees)
    // its edge stands in: a floor to the horizon reads on as at the edge
    return texture(u_dome_radiance_maps, vec3(clamp(ndc * 0.5 + 0.5, 0.0, 1.0), float(layer)));
}

// The visibility along a reflection R at P: the ray of dome_ray_lit with a cone of half-angle
// tangent ``spread``, marched through the map of the direction nearest R where P is lit, among
// the DOME_RAY_CANDIDATES nearest R that face P by DOME_RAY_MIN_COS at least (a map where P is
// lit sees the ray leave from a lit surface, so a floor under a ball hides it; where a
// direction grazes P, its plane rises so fast across the map that a curved receiver a few
// texels above a floor reads lit from under it); 0 where P is lit in none of them (the sky
// around R is hidden), -1 where no direction faces P so; ``met``: where the maps carry their
// occluders' radiance, that of the caster the ray met (dome_radiance_toward), else 0.
const int DOME_RAY_CANDIDATES = 4;
const float DOME_RAY_MIN_COS = 0.3;
float dome_reflection_lit(vec3 P, vec3 N, vec3 R, float spread, out vec3 met) {
    met = vec3(0.0);
    int along = 0;  // the direction nearest R, whichever way it faces P
    float along_cos = -2.0;
    int nearest[DOME_RAY_CANDIDATES];
    float cosines[DOME_RAY_CANDIDATES];
    for (int k = 0; k < DOME_RAY_CANDIDATES; ++k) {
        nearest[k] = -1;
        cosines[k] = -2.0;
    }
    for (int i = 0; i < u_dome_direction_count; ++i) {
        vec3 w = dome_directions[i].direction.xyz;
        float c = dot(w, R);
        if (c > along_cos) {
            along_cos = c;
            along = i;
        }
        if (dot(N, w) < DOME_RAY_MIN_COS) continue;
        if (c <= cosines[DOME_RAY_CANDIDATES - 1]) continue;
        int k = DOME_RAY_CANDIDATES - 1;
        for (; k > 0 && c > cosines[k - 1]; --k) {
            cosines[k] = cosines[k - 1];
            nearest[k] = nearest[k - 1];
        }
        cosines[k] = c;
        nearest[k] = i;
    }
    if (nearest[0] < 0) return -1.0;
    // the two nearest maps where P is lit, weighted by how near R each is: one map alone
    // switched from pixel to pixel where two were as near, and their answers for a grazing ray
    // differ by their texels and bias (a stepped, jagged horizon on a glossy ball)
    vec2 visible = vec2(0.0), weight = vec2(0.0);
    vec3 hit = P;  // where the ray is hidden: at P where it is lit in no map
    int found = 0;
    for (int k = 0; k < DOME_RAY_CANDIDATES && nearest[k] >= 0 && found < 2; ++k) {
        int i = nearest[k];
        int layer;
        if (dome_direction_open(i, P, N, dot(N, dome_directions[i].direction.xyz), layer)) {
            vec3 at;
            visible[found] = dome_ray_lit(layer, P, N, R, spread, at);
            weight[found] = exp(u_dome_lobe_limit * (cosines[k] - 1.0));
            if (found == 0 || visible[1] < visible[0]) hit = at;
            ++found;
        }
    }
    if (found == 0) hit = P;
    // the second map's weight fades in only where it is about as near R as the first
    if (found == 2) weight.y *= clamp(1.0 - (weight.x - weight.y) / max(weight.x, 1e-6) * 4.0, 0.0, 1.0);
    float v = found == 0 ? 0.0 : dot(visible, weight) / max(weight.x + weight.y, 1e-30);
    // the first of the nearest directions whose layer holds a face at the hit: a ray grazing a
    // floor meets its top, which the nearest direction, just above the horizon, does not hold
    if (u_dome_bounce && v < 1.0) {
        vec4 there = dome_radiance_toward(along, hit);
        for (int k = 0; k < DOME_RAY_CANDIDATES && nearest[k] >= 0 && there.a < 0.5; ++k)
            if (nearest[k] != along) there = dome_radiance_toward(nearest[k], hit);
        met = there.a > 0.0 ? there.rgb / there.a : vec3(0.0);
    }
    return v;
}

// The lobe's share its own reflection ray decides: what the reflection kernel, never sharper
// than the directions resolve (u_dome_lobe_limit), cannot follow: 1 for a mirror, a third at
// roughness 0.5 for 32 directions, 0 from 0.6. Its cone's half-angle tangent is 2α (α =
// roughness²: about the GGX lobe's reflected half-width).
const float DOME_LOBE_SPREAD = 2.0;
vec2 dome_sharp_lobe(float roughness) {
    float alpha = roughness * roughness;
    return vec2(clamp(1.0 - u_dome_lobe_limit * 2.0 * alpha * alpha, 0.0, 1.0), DOME_LOBE_SPREAD * alpha);
}

// The specular visibility of a lobe of this roughness at P: the kernel's (``kernel``, from
// the directions' sum) for its wide part, its reflection ray's for the sharp part. Where the
// maps carry their occluders' radiance, what the ray met takes the sky's place in the sharp
// part: dome_reflected_occluder, in the environment's units, for the shading pass to add as
// it adds the sky's reflection (common/ibl.glsl; SSR's composite takes it away with it).
float dome_specular_visibility(vec3 P, vec3 N, vec3 R, float roughness, float kernel) {
    dome_reflected_occluder = vec3(0.0);
    vec2 sharp = dome_sharp_lobe(roughness);
    if (sharp.x <= 0.0) return kernel;
    vec3 met;
    float ray = dome_reflection_lit(P, N, R, sharp.y, met);
    if (ray < 0.0) return kernel;
    dome_reflected_occluder = sharp.x * (1.0 - ray) * met;
    return mix(kernel, ray, sharp.x);
}

// The sky's RGB over its luminance toward direction d (green from the luminance being 1).
vec3 dome_direction_colour(DomeDirection d) {
    return vec3(d.info.z, (1.0 - REC709_LUMA.r * d.info.z - REC709_LUMA.b * d.info.w) / REC709_LUMA.g, d.info.w);
}
#endif
