// Interleaved gradient noise (Jimenez 2014): a per-pixel value in [0, 1) whose neighbours
// differ, so a blur, an upsample or a sum over samples averages it out.
float interleaved_gradient_noise(vec2 pixel) {
    return fract(52.9829189 * fract(dot(pixel, vec2(0.06711056, 0.00583715))));
}
