// HDR values on their way into half-float targets (lighting, forward, transparent, SSR, bloom
// and dome background outputs): a NaN component becomes 0 and is counted (render.json stats
// "nonfinite_pixels"), everything else, infinities included, is clamped to +-HDR_MAX, so no
// NaN or Inf reaches bloom, the display or a file. HDR_MAX is 2^12, twelve stops above 1:
// headroom for exposure changes in the EXRs, far below half float's 65504 so the additive
// passes cannot overflow (docs/post-processing.md, "No blown-out or lost pixels"; usdrender/gpu/finite.py).
const float HDR_MAX = 4096.0;
layout(std430, binding = BINDING_NON_FINITE) buffer NonFinite { uint nonfinite_writes; };

vec3 finite_hdr(vec3 c) {
    bvec3 nan = isnan(c);
    if (any(nan)) {
        atomicAdd(nonfinite_writes, 1u);
        c = mix(c, vec3(0.0), nan);
    }
    return clamp(c, -HDR_MAX, HDR_MAX);
}
