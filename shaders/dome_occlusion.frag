#version 430
// The domes' visibility (common/dome_visibility.glsl: diffuse RGB and specular fractions) at
// 1/u_scale of the G-buffer's resolution: texel q resolves G-buffer pixel q * u_scale, as
// common/surface_upsample.glsl reads it back. Empty pixels are open (1). The jittered taps'
// noise is then blurred by shaders/ssao_blur.frag, with the surface written here.
// DOME_REFINE: a pass at twice this scale resolved its texels first (u_coarse, blurred); a
// texel whose four coarse neighbours match its surface and agree in value takes their depth-
// and normal-weighted mean; the others are listed for shaders/dome_occlusion_refine.comp to
// look the maps up (usdrender/passes/dome_occlusion.py: eighth, then quarter, then half
// resolution at 1080p).
#include "common/deferred.glsl"
#include "common/dome_visibility.glsl"
#include "common/camera.glsl"
#include "common/dome_surface.glsl"
uniform int u_scale;

layout(location = 0) out vec4 out_visibility;  // diffuse RGB, specular
layout(location = 1) out vec4 out_surface;  // view-space normal and z, for the blur (0: empty)

#ifdef DOME_REFINE
uniform sampler2D u_coarse;          // (diffuse RGB, specular) at texel q for pixel q * 2 u_scale
uniform sampler2D u_coarse_surface;  // its view normal and z (0: empty)
uniform float u_refine_tolerance;    // the largest spread of the four values taken as smooth
// the texels left to shaders/dome_occlusion_refine.comp (x | y << 16)
layout(std430, binding = BINDING_DOME_REFINE) buffer DomeRefine {
    uint refine_count;
    uint refine_texels[];
};

// The coarse texels' mean around this texel, weighted as the upsample weighs them; false where
// one of the four is another surface (depth beyond 3.75 % or normals beyond ~33 degrees) or their
// values spread by more than the tolerance: a silhouette, a crease, a contact shadow's edge,
// a mirror's horizon.
bool coarse_agree(vec4 surface, out vec4 mean) {
    vec2 c = (gl_FragCoord.xy - 0.5) * 0.5;  // texel p is pixel p * u_scale: coarse p / 2
    ivec2 base = ivec2(floor(c));
    vec2 f = c - vec2(base);
    ivec2 hi = textureSize(u_coarse, 0) - 1;
    vec4 sum = vec4(0.0), lo = vec4(2.0), top = vec4(-1.0);
    float weight = 0.0, least = 1.0;
    for (int j = 0; j < 2; ++j) {
        for (int i = 0; i < 2; ++i) {
            ivec2 q = clamp(base + ivec2(i, j), ivec2(0), hi);
            vec4 sq = texelFetch(u_coarse_surface, q, 0);
            // (n.n_q)^8 by squaring, as the blur weighs its taps
            float n = max(dot(sq.xyz, surface.xyz), 0.0);
            n *= n;
            n *= n;
            float similar = sq.w == 0.0 ? 0.0
                          : max(0.0, 1.0 - abs(sq.w - surface.w) / (0.05 * abs(surface.w))) * n * n;
            least = min(least, similar);
            vec4 value = texelFetch(u_coarse, q, 0);
            lo = min(lo, value);
            top = max(top, value);
            float w = (i == 0 ? 1.0 - f.x : f.x) * (j == 0 ? 1.0 - f.y : f.y) * similar;
            sum += w * value;
            weight += w;
        }
    }
    mean = sum / max(weight, 1e-6);
    return least > 0.25 && all(lessThanEqual(top - lo, vec4(u_refine_tolerance)));
}
#endif

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy) * u_scale;
    Surface s;
    if (!gbuffer_surface(px, s)) {
        out_visibility = vec4(1.0);
        out_surface = vec4(0.0);
        return;
    }
    out_surface = vec4(normalize(mat3(u_view) * s.normal), (u_view * vec4(s.position, 1.0)).z);
#ifdef DOME_REFINE
    vec4 mean;
    bool smooth_here = coarse_agree(out_surface, mean);
    out_visibility = mean;
    // the others are looked up by a compute pass that packs them into whole SIMD groups: a
    // branch here would run every pixel block a silhouette crosses at a lookup's cost
    if (!smooth_here)
        refine_texels[atomicAdd(refine_count, 1u)] = uint(gl_FragCoord.x) | (uint(gl_FragCoord.y) << 16u);
#else
    out_visibility = surface_dome_visibility(s);
#endif
}
