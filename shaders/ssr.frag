#version 430
// Screen-space reflections: the reflection of the view ray about the G-buffer normal, traced
// over the depth buffer with McGuire & Mara's (2014) perspective-correct DDA (one pixel per
// step in the major axis, times the stride, with a per-pixel jitter), a thickness test,
// binary refinement, and fades near the screen edges, for rays toward the camera and with
// roughness. This pass traces (at full or half resolution); ssr_composite.frag weights the
// result by the material's Schlick Fresnel at n.v and adds it.
#include "common/gbuffer.glsl"
#include "common/view_space.glsl"
#include "common/noise.glsl"

uniform sampler2D u_albedo_roughness;
uniform sampler2D u_source;  // HDR radiance to reflect
uniform float u_near;
uniform float u_max_distance;
uniform float u_thickness;
uniform float u_stride;
uniform int u_max_steps;
uniform int u_refine_steps;
uniform float u_edge_fade;
uniform float u_max_roughness;
uniform int u_scale;  // G-buffer texels per traced texel

// rgb: colour at the hit; a: 0 for no hit, else the screen-edge and toward-camera fades
// (at least 1/1024, so a hit stays a hit)
out vec4 out_reflection;

// View-space depth of the visible surface at an exact window position: the view ray through
// that position meets the plane of the texel's surface (its position and normal). Exact on
// planes, so rays leaving a surface at a grazing angle do not hit their own texels the way
// a texel-centre depth would let them.
float scene_z(vec2 frag) {
    ivec2 q = ivec2(frag);
    float d = texelFetch(u_depth, q, 0).r;
    if (d <= 0.0) return -1e30;  // empty: infinitely far
    vec3 Pq = view_position_at(vec2(q) + 0.5, d);
    float metallic; uint material;
    vec3 Nq = view_normal(q, metallic, material);
    vec3 A = view_position_at(frag, 1.0), B = view_position_at(frag, 0.5);
    float denom = dot(B - A, Nq);
    if (abs(denom) < 1e-6 * length(B - A)) return Pq.z;
    return A.z + dot(Pq - A, Nq) / denom * (B.z - A.z);
}

// March from view-space point O along unit R; on a hit returns true and the hit pixel.
bool trace(vec3 O, vec3 R, float jitter, out vec2 hit) {
    float len = u_max_distance;
    if (O.z + R.z * len > -u_near) len = (-u_near - O.z) / R.z;  // stop at the near plane
    vec3 E = O + R * len;
    vec4 H0 = u_projection * vec4(O, 1.0), H1 = u_projection * vec4(E, 1.0);
    float k0 = 1.0 / H0.w, k1 = 1.0 / H1.w;
    vec3 Q0 = O * k0, Q1 = E * k1;  // homogeneous view positions interpolate linearly
    vec2 P0 = (H0.xy * k0 * 0.5 + 0.5) * u_size, P1 = (H1.xy * k1 * 0.5 + 0.5) * u_size;
    vec2 delta = P1 - P0;
    if (dot(delta, delta) < 1e-4) { P1 += vec2(0.01); delta = P1 - P0; }
    bool permute = abs(delta.x) < abs(delta.y);
    if (permute) { delta = delta.yx; P0 = P0.yx; P1 = P1.yx; }
    float step_dir = sign(delta.x);
    float inv_dx = step_dir / delta.x;
    vec3 dQ = (Q1 - Q0) * inv_dx * u_stride;
    float dk = (k1 - k0) * inv_dx * u_stride;
    vec2 dP = vec2(step_dir, delta.y * inv_dx) * u_stride;
    vec2 P = P0 + dP * jitter;
    vec3 Q = Q0 + dQ * jitter;
    float k = k0 + dk * jitter;
    float end = P1.x * step_dir;
    float prev_z = O.z;
    for (int i = 0; i < u_max_steps && P.x * step_dir <= end; ++i) {
        vec2 Pn = P + dP;
        vec3 Qn = Q + dQ;
        float kn = k + dk;
        float z_max = Qn.z / kn;  // the ray's depth range over this step
        float z_min = prev_z;
        if (z_min > z_max) { float t = z_min; z_min = z_max; z_max = t; }
        vec2 frag = permute ? Pn.yx : Pn;
        if (any(lessThan(frag, vec2(0.0))) || any(greaterThanEqual(frag, u_size))) return false;
        // cheap test on the texel-centre depth first, with slack for the depth change
        // across a texel; the plane-exact one only when it passes
        float d = texelFetch(u_depth, ivec2(frag), 0).r;
        float sz = d > 0.0 ? view_z(d) : -1e30;
        float slack = u_thickness + 0.02 * abs(sz);
        if (z_max < sz - u_thickness - slack || z_min > sz + slack) {
            prev_z = Qn.z / kn;
            P = Pn; Q = Qn; k = kn;
            continue;
        }
        sz = scene_z(frag);
        if (z_max >= sz - u_thickness && z_min <= sz) {
            // binary refinement between the last miss (P) and this hit (Pn)
            vec2 lo = P, hi_p = Pn;
            vec3 lo_q = Q, hi_q = Qn;
            float lo_k = k, hi_k = kn;
            for (int j = 0; j < u_refine_steps; ++j) {
                vec2 mp = (lo + hi_p) * 0.5;
                vec3 mq = (lo_q + hi_q) * 0.5;
                float mk = (lo_k + hi_k) * 0.5;
                vec2 mf = permute ? mp.yx : mp;
                float mz = mq.z / mk, msz = scene_z(mf);
                if (mz <= msz && mz >= msz - u_thickness) { hi_p = mp; hi_q = mq; hi_k = mk; }
                else { lo = mp; lo_q = mq; lo_k = mk; }
            }
            hit = permute ? hi_p.yx : hi_p;
            return true;
        }
        prev_z = Qn.z / kn;
        P = Pn; Q = Qn; k = kn;
    }
    return false;
}

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy) * u_scale;  // the G-buffer texel traced for this texel
    out_reflection = vec4(0.0);
    if (!covered(px)) return;
    vec4 ar = texelFetch(u_albedo_roughness, px, 0);
    if (ar.a >= u_max_roughness) return;  // fully faded by roughness (see the composite)
    float metallic; uint material;
    vec3 P = view_position(px);
    vec3 N = view_normal(px, metallic, material);
    vec3 V = normalize(P);  // camera to surface
    vec3 R = reflect(V, N);
    // rays back toward the eye mostly find the unseen back sides of objects: fade them out
    float toward_camera = 1.0 - smoothstep(0.5, 0.9, R.z);
    if (toward_camera <= 0.0) return;
    float jitter = interleaved_gradient_noise(gl_FragCoord.xy);  // the stride's start offset
    vec3 O = P + N * (0.002 * abs(P.z));
    vec2 hit;
    if (!trace(O, R, u_stride > 1.0 ? jitter : 0.0, hit)) return;
    vec2 uv = hit / u_size;
    vec2 edge = clamp(min(uv, 1.0 - uv) / max(u_edge_fade, 1e-5), 0.0, 1.0);
    out_reflection = vec4(texelFetch(u_source, ivec2(hit), 0).rgb,
                          max(edge.x * edge.y * toward_camera, 1.0 / 1024.0));
}
