#version 430
// Separable depth- and normal-aware blur of the AO (run along x, then y) at the AO's own
// resolution, and of the dome_occlusion pass's two channels (every channel alike): removes the
// noise tile's pattern without bleeding across silhouettes (taps
// whose view depth differs by more than 5 % get no weight) or creases (the weight falls with
// the normals' angle). Normals and depths come from the AO pass's surface texture, one
// fetch a tap instead of decoding the G-buffer's.
uniform sampler2D u_ao;
uniform sampler2D u_surface;  // at the AO's resolution: view-space normal, z (0: nothing drawn)
uniform ivec2 u_direction;
uniform int u_blur_radius;

out vec4 out_ao;

void main() {
    ivec2 ao_px = ivec2(gl_FragCoord.xy);
    vec4 surface = texelFetch(u_surface, ao_px, 0);
    if (surface.w == 0.0) { out_ao = vec4(1.0); return; }
    float z = surface.w;
    vec3 n = surface.xyz;
    vec4 sum = vec4(0.0);
    float weight = 0.0;
    ivec2 hi = textureSize(u_ao, 0) - 1;
    for (int i = -u_blur_radius; i <= u_blur_radius; ++i) {
        ivec2 q = clamp(ao_px + u_direction * i, ivec2(0), hi);
        vec4 sq = texelFetch(u_surface, q, 0);
        if (sq.w == 0.0) continue;
        // (n.n_q)^16 by squaring: pow() is exp2(16 log2 x) on llvmpipe, per tap
        float c = max(dot(sq.xyz, n), 0.0);
        c *= c;
        c *= c;
        c *= c;
        float w = max(0.0, 1.0 - abs(sq.w - z) / (0.05 * abs(z))) * c * c;
        sum += w * texelFetch(u_ao, q, 0);
        weight += w;
    }
    out_ao = weight > 0.0 ? sum / weight : texelFetch(u_ao, ao_px, 0);
}
