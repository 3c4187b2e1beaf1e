#version 430
// Which full-resolution pixels take the light loop's half-rate estimate (usdrender/passes/
// lighting.py, docs/lights.md "Shading rate"): texel q decides for the pixels between its
// samples, 2 q + (1, 0), 2 q + (0, 1) and 2 q + (1, 1) (r, g and b), which mix samples q and
// q + (1, 0), q and q + (0, 1), and all four of q ... q + (1, 1). A pixel takes it where its
// samples and the pixel itself lie on one surface (common/coarse_samples.glsl: sample q's,
// normals within 18 degrees, positions within 1 % of the view distance of its tangent plane;
// the pixel's normal within 0.5 degrees of its samples' mix) with one set of shading inputs,
// and the light is a smooth ramp at each sample
// (lighting_curvature.frag): the bilinear estimate is then within LIGHT_ERROR of the loop's
// value. A pixel with no surface takes it too (the estimate's draw gives it the domes'
// background). Deciding here, at a quarter of the pixels, leaves lighting_upsample.frag one fetch.
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/gbuffer.glsl"
#include "common/deferred.glsl"
#include "common/coarse_samples.glsl"

uniform vec3 u_camera_position;
uniform sampler2D u_light_curvature;  // each sample's relative second differences
out vec4 out_cells;

// Largest error of the estimate, relative to the pixel's light: 1/128, under one 8-bit step of
// the display (2.2 / 255 relative at full scale) at any brightness. Bilinear interpolation
// between samples is off by at most an eighth of their relative second differences.
const float LIGHT_ERROR = 1.0 / 128.0;
// the pixel's normal within 0.5 degrees of its samples' mix (cosine): light that follows the
// normal (n.l, a lobe) moves with a normal map's detail, not with the samples' ramp
const float SAME_DETAIL = 0.99996;

// Whether sample q + o (pixel 2 (q + o)) exists, shades as s and has a smooth light (past the
// frame's last sample a pixel has none to mix: the full loop's).
bool smooth_sample(ivec2 q, ivec2 o, Surface s, float d, ivec2 size) {
    ivec2 own, at;  // pixel 2 q + o's samples: q and q + o (common/coarse_select.glsl)
    vec2 f;
    return coarse_samples(2 * q + o, size, own, at, f)
           && texelFetch(u_light_curvature, at, 0).r <= 8.0 * LIGHT_ERROR
           && same_shading(2 * at, s, d);
}

// The normal at pixel g.
vec3 normal_at(ivec2 g) {
    vec3 n;
    float metallic;
    uint material;
    unpack_normal_material(texelFetch(u_normal_material, g, 0), n, metallic, material);
    return n;
}

// Whether pixel 2 q + o, inside the frame, takes the estimate: where it has no surface (the
// estimate's draw gives it the domes' background), or where its samples ``hold``, it shades
// as s and its normal is the samples' mix ``mixed`` within SAME_DETAIL (a normal map's detail
// between the samples is the pixel's own: its light is its loop's).
bool takes(ivec2 q, ivec2 o, bool hold, Surface s, float d, bool surface, vec3 mixed) {
    ivec2 g = 2 * q + o;
    if (any(greaterThanEqual(g, ivec2(u_size)))) return false;
    if (texelFetch(u_depth, g, 0).r <= 0.0) return true;
    return surface && hold && dot(normal_at(g), normalize(mixed)) >= SAME_DETAIL && same_shading(g, s, d);
}

void main() {
    ivec2 q = ivec2(gl_FragCoord.xy);
    Surface s;
    ivec2 size = textureSize(u_light_curvature, 0);
    bool surface = gbuffer_surface(2 * q, s);
    bool x = false, y = false, xy = false;
    float d = surface ? length(s.position - u_camera_position) : 0.0;
    vec3 nx = s.normal, ny = s.normal, nxy = s.normal;  // the samples' normals (when they hold)
    if (surface && texelFetch(u_light_curvature, q, 0).r <= 8.0 * LIGHT_ERROR) {
        x = smooth_sample(q, ivec2(1, 0), s, d, size);
        y = smooth_sample(q, ivec2(0, 1), s, d, size);
        xy = x && y && smooth_sample(q, ivec2(1, 1), s, d, size);
        nx = x ? normal_at(2 * (q + ivec2(1, 0))) : nx;
        ny = y ? normal_at(2 * (q + ivec2(0, 1))) : ny;
        nxy = xy ? normal_at(2 * (q + 1)) : nxy;
    }
    out_cells = vec4(float(takes(q, ivec2(1, 0), x, s, d, surface, s.normal + nx)),
                     float(takes(q, ivec2(0, 1), y, s, d, surface, s.normal + ny)),
                     float(takes(q, ivec2(1, 1), xy, s, d, surface, s.normal + nx + ny + nxy)), 0.0);
}
