#version 430
// Jimenez 2014 (Call of Duty: Advanced Warfare) 13-tap downsample: five overlapping 2x2 boxes,
// weighted 0.5 (centre) and 0.125 (corners). Later levels take each box corner as one bilinear
// tap. The first level reads the full-resolution image texel by texel instead, so the bright
// pass runs per pixel (as the composite subtracts it) and, with u_karis, weighs each tap by
// 1 / (1 + luma) (Karis 2014): a lone very bright pixel (a firefly) then blooms as its
// neighbourhood does instead of as a dot.
#include "common/bloom_bright.glsl"
#include "common/colour.glsl"
uniform sampler2D u_source;  // linear filtering, clamped to the edge
uniform vec2 u_texel;        // one texel of the source, in uv
uniform bool u_prefilter;
uniform bool u_karis;

out vec4 out_color;

vec3 tap(vec2 uv, float x, float y) {
    return max(texture(u_source, uv + u_texel * vec2(x, y)).rgb, vec3(0.0));
}

// the 2x2 texels whose shared corner lies (x, y) texels from the centre corner, each through
// the bright pass (clamped to the edge, as the bilinear taps are)
vec3 box(ivec2 corner, int x, int y) {
    ivec2 size = textureSize(u_source, 0) - 1;
    ivec2 p = corner + ivec2(x, y);
    vec3 s = bright(texelFetch(u_source, clamp(p + ivec2(-1, -1), ivec2(0), size), 0).rgb)
           + bright(texelFetch(u_source, clamp(p + ivec2(0, -1), ivec2(0), size), 0).rgb)
           + bright(texelFetch(u_source, clamp(p + ivec2(-1, 0), ivec2(0), size), 0).rgb)
           + bright(texelFetch(u_source, clamp(p, ivec2(0), size), 0).rgb);
    return s * 0.25;
}

// a tap's share: with u_karis its weight over 1 + its luma, so a tap holding a firefly counts
// for little against its twelve neighbours wherever it lies (per box, as Jimenez weighs them,
// a firefly in the centre texels is in all five boxes and passes whole)
float karis(vec3 c) {
    return u_karis ? 1.0 / (1.0 + dot(c, REC709_LUMA)) : 1.0;
}

void main() {
    vec2 uv = (floor(gl_FragCoord.xy) * 2.0 + 1.0) * u_texel;  // the source texel corner at the centre
    vec3 s[13];
    const vec2 offsets[13] = vec2[](vec2(-2, 2), vec2(0, 2), vec2(2, 2), vec2(-2, 0), vec2(0, 0),
                                    vec2(2, 0), vec2(-2, -2), vec2(0, -2), vec2(2, -2),
                                    vec2(-1, 1), vec2(1, 1), vec2(-1, -1), vec2(1, -1));
    // the five overlapping boxes as per-tap weights: centre 0.125, edges 0.0625, corners
    // 0.03125, the inner four 0.125
    const float weights[13] = float[](0.03125, 0.0625, 0.03125, 0.0625, 0.125, 0.0625, 0.03125,
                                      0.0625, 0.03125, 0.125, 0.125, 0.125, 0.125);
    ivec2 o = ivec2(floor(gl_FragCoord.xy)) * 2 + 1;
    vec3 color = vec3(0.0);
    float total = 0.0;
    for (int n = 0; n < 13; ++n) {
        ivec2 at = ivec2(offsets[n]);
        vec3 c = u_prefilter ? box(o, at.x, at.y) : tap(uv, offsets[n].x, offsets[n].y);
        float w = weights[n] * (u_prefilter ? karis(c) : 1.0);
        color += w * c;
        total += w;
    }
    out_color = vec4(color / total, 1.0);
}
