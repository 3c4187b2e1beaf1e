// The world-space direction a pixel looks along, from the inverse view-projection (reversed Z:
// depth 1 is the near plane). Two points on the pixel's ray, so orthographic cameras work too.
vec3 view_ray(mat4 inverse_view_projection, vec2 size, vec2 pixel) {
    vec2 ndc = pixel / size * 2.0 - 1.0;
    vec4 near = inverse_view_projection * vec4(ndc, 1.0, 1.0);
    vec4 mid = inverse_view_projection * vec4(ndc, 0.5, 1.0);
    return normalize(mid.xyz / mid.w - near.xyz / near.w);
}
