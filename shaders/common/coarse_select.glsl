// Which samples of a coarser level (half the resolution of the finer one) a finer texel mixes,
// shared by the shadow mask's upsample (common/coarse_samples.glsl on_surface) and the light
// loop's half-rate estimate (lighting_cells.frag, lighting_upsample.frag): texel t lies on
// sample t / 2 where t is even along an axis, and halfway between it and the next one where t
// is odd. The frame's last row or column has no next sample where it is odd: such a texel has
// nothing to mix (it takes its own value), rather than a copy of its neighbour's sample.

// Whether sample q exists in a coarser level of ``coarse_size`` samples.
bool in_coarse_level(ivec2 q, ivec2 coarse_size) {
    return all(lessThan(q, coarse_size));
}

// Texel t's samples in the coarser level: q0, q1 (q0 where t is even along an axis, the next
// sample where it is odd), and the bilinear weights f of q1 against q0 (0 or 1/2); false
// where q1 lies past the coarser level's last sample.
bool coarse_samples(ivec2 t, ivec2 coarse_size, out ivec2 q0, out ivec2 q1, out vec2 f) {
    q0 = t / 2;
    ivec2 odd = t - 2 * q0;  // 1 where t lies between two samples along that axis
    q1 = q0 + odd;
    f = vec2(odd) * 0.5;
    return in_coarse_level(q1, coarse_size);
}
