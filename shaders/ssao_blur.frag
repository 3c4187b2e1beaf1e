#version 430
// Separable depth- and normal-aware blur of the AO (run along x, then y) at the AO's own
// resolution: removes the noise tile's pattern without bleeding across silhouettes (taps
// whose view depth differs by more than 5 % get no weight) or creases (the weight falls with
// the normals' angle).
#include "common/gbuffer.glsl"
#include "common/view_space.glsl"
uniform sampler2D u_ao;
uniform int u_scale;  // G-buffer texels per AO texel
uniform ivec2 u_direction;
uniform int u_blur_radius;

out float out_ao;

vec3 normal_at(ivec2 px) {
    vec3 n; float metallic; uint material;
    unpack_normal_material(texelFetch(u_normal_material, px, 0), n, metallic, material);
    return n;
}

void main() {
    ivec2 ao_px = ivec2(gl_FragCoord.xy);
    float d = texelFetch(u_depth, ao_px * u_scale, 0).r;
    if (d <= 0.0) { out_ao = 1.0; return; }
    float z = view_z(d);
    vec3 n = normal_at(ao_px * u_scale);
    float sum = 0.0, weight = 0.0;
    ivec2 hi = textureSize(u_ao, 0) - 1;
    for (int i = -u_blur_radius; i <= u_blur_radius; ++i) {
        ivec2 q = clamp(ao_px + u_direction * i, ivec2(0), hi);
        float dq = texelFetch(u_depth, q * u_scale, 0).r;
        if (dq <= 0.0) continue;
        // (n.n_q)^16 by squaring: pow() is exp2(16 log2 x) on llvmpipe, per tap
        float c = max(dot(normal_at(q * u_scale), n), 0.0);
        c *= c;
        c *= c;
        c *= c;
        float w = max(0.0, 1.0 - abs(view_z(dq) - z) / (0.05 * abs(z))) * c * c;
        sum += w * texelFetch(u_ao, q, 0).r;
        weight += w;
    }
    out_ao = weight > 0.0 ? sum / weight : texelFetch(u_ao, ao_px, 0).r;
}
