// One bounce of indirect diffuse light from the reflective shadow maps' virtual point lights
// (usdrender/gpu/indirect_maps.py, docs/lights.md "Indirect light"). INDIRECT is 1 where the
// maps are wired (usdrender.passes.lighting.light_loop_defines); without, the term is 0 and
// none of this is compiled.
//
// A VPL is a diffuse patch of reflected flux F, normal n_p, area A at x_p. A point x of
// normal n receives the irradiance F cos_p cos_x / (pi d^2 + A): the point form factor, with
// A bounding it near the patch as a disk's coaxial form factor A / (pi d^2 + A) does. No
// visibility between the two: light leaks through thin walls (the known limit of the method).
// A VPL in x's own plane gives exactly 0 (cos_p = 0), so a lone plane has no indirect light.
// Near a join, the maps' texels around x's own are the squares they are (near_field).
// The specular lobe reflects the same VPLs (preview_surface only, rough lobes: the sharp ones
// are SSR's): a split sum whose incident light is the VPLs' mean radiance about the lobe's
// dominant direction D, cosine-weighted over the directions above x's horizon.
#include "common/constants.glsl"
#include "common/brdf.glsl"
#ifndef BLINN_PHONG
#define BLINN_PHONG 0
#endif
#ifndef INDIRECT
#define INDIRECT 0
#endif
#if INDIRECT
#define MAX_VPLS 1024
#define PATCH_MARGIN 0.02  // of the patch's side (usdrender/scene/radiosity.py has none)
layout(std140, binding = BINDING_VPLS) uniform Vpls {
    vec4 vpl_position[MAX_VPLS];  // xyz, w: the patch's area
    vec4 vpl_normal[MAX_VPLS];
    vec4 vpl_flux[MAX_VPLS];      // rgb: reflected flux
};
uniform int u_vpl_count;

// the VPL's point kernel at P: irradiance per unit flux (the cosines times |d|); a hair off
// the VPL's plane still counts as in it. The hair grows with the patch's size where the
// receiver faces away from the VPL: a thin wall's far side (its own VPLs, where the depth
// buffer's imprecision puts points of the near side) would light the near side in a spot at
// each VPL; a perpendicular join (a floor lighting its wall) keeps all of its light
float vpl_kernel(vec3 P, vec3 N, vec4 q, vec3 n_p, out float cos_p) {
    vec3 d = P - q.xyz;
    float d2 = dot(d, d);
    float hair = 1e-4 * sqrt(d2) + PATCH_MARGIN * sqrt(q.w) * max(0.0, -dot(n_p, N));
    cos_p = max(0.0, dot(n_p, d) - hair);
    float cos_x = max(0.0, -dot(N, d));
    return cos_p * cos_x / max(d2 * (PI * d2 + q.w), 1e-30);
}

// The near field of the first bounce (docs/lights.md, "Near field of the gather"): the 4 x 4
// texels of each map nearest P's projection light P as the squares they are (patch_form_factor)
// instead of as points, where they are near (within NEAR_FIELD patch sides), the planes meet
// at a join (n . n_p above NEAR_FACING) and the texel is flat (a curved surface's is no
// square); E gets the difference. A fixed number of texels per map, not a test per VPL:
// llvmpipe would run the exact square for every VPL. The difference is weighed so that it
// changes continuously as P moves: by the texel's offset from P's projection (full within 1.5
// texels, none at the window's edge, so no texel enters or leaves it at once), its distance
// (full within NEAR_FULL sides), the planes' angle (over NEAR_FADE) and its flatness. Cut
// hard, the near field drew steps along the map's texels on the floor beside the default
// scene's red sphere, which the 1/4-resolution gather's upsample showed as 4-pixel stairs.
#define NEAR_TEXELS 2  // the window: 2 NEAR_TEXELS texels each way
#define NEAR_FIELD 2.0
#define NEAR_FULL 1.5
#define NEAR_FACING -0.7
#define NEAR_FADE 0.3
uniform sampler2D u_vpl_texels;  // the maps' texels: rows [0, h) position (w: area), then normal
                                 // (w: how flat, indirect_maps.flat_texels), flux
uniform sampler2D u_vpl_views;   // row k: map k's world to clip (4 texels, its rows), its tile (x, y, size)
uniform int u_vpl_view_count;

// 2 pi times the vector form factor of the great-circle arc a -> b (unit vectors)
vec3 vpl_arc(vec3 a, vec3 b) {
    vec3 c = cross(a, b);
    float s = length(c);
    return s > 1e-20 ? c * (atan(s, dot(a, b)) / s) : vec3(0.0);
}

// Irradiance per unit flux at a receiver of normal N of a Lambertian square of ``area``
// centred c from it in the plane of n_p, two sides along the receiver's horizon, clipped to
// it (usdrender/scene/radiosity.py, patch_form_factor, the same steps)
float vpl_square(vec3 c, vec3 N, vec3 n_p, float area) {
    vec3 t1 = cross(N, n_p);
    vec3 other = cross(n_p, abs(n_p.x) < 0.9 ? vec3(1.0, 0.0, 0.0) : vec3(0.0, 1.0, 0.0));
    t1 = normalize(dot(t1, t1) > 1e-8 ? t1 : other);
    vec3 t2 = cross(n_p, t1);
    float h = 0.5 * sqrt(area);
    float a = dot(N, c);
    float b = h * dot(N, t2);
    float cut = b != 0.0 ? -a / b : 0.0;
    float v0 = a - b < 0.0 ? cut : -1.0;
    float v1 = a + b < 0.0 ? cut : 1.0;
    vec3 u = h * t1, w = h * t2;
    vec3 q0 = normalize(c - u + v0 * w), q1 = normalize(c + u + v0 * w);
    vec3 q2 = normalize(c + u + v1 * w), q3 = normalize(c - u + v1 * w);
    vec3 F = vpl_arc(q0, q1) + vpl_arc(q1, q2) + vpl_arc(q2, q3) + vpl_arc(q3, q0);
    return max(a - b, a + b) > 0.0 ? abs(dot(F, N)) / (2.0 * PI * area) : 0.0;
}

// the maps whose texels near P's own are summed: at most NEAR_VIEWS of them, found first, so
// that the exact squares cost the same however many maps there are (a point lies in one face
// of a sphere light's six; llvmpipe would run every map's squares for every pixel otherwise)
#define NEAR_VIEWS 4

// the window's weight of a texel whose centre is ``offset`` texels from P's projection, per
// axis: 1 within 1.5 texels, 0 at 2 (the 4 x 4 window's edge, where texels leave it)
vec2 near_window(vec2 offset) {
    return clamp(4.0 - 2.0 * abs(offset), 0.0, 1.0);
}

vec3 near_field(vec3 P, vec3 N) {
    ivec4 found_view = ivec4(0);
    vec2 found_at[NEAR_VIEWS];  // P's projection, in texels of the map
    int found = 0;
    for (int k = 0; k < u_vpl_view_count && found < NEAR_VIEWS; ++k) {
        vec4 X = vec4(P, 1.0);
        vec2 clip = vec2(dot(texelFetch(u_vpl_views, ivec2(0, k), 0), X),
                         dot(texelFetch(u_vpl_views, ivec2(1, k), 0), X));
        float w = dot(texelFetch(u_vpl_views, ivec2(3, k), 0), X);
        float size = texelFetch(u_vpl_views, ivec2(4, k), 0).z;
        vec2 at = (clip / max(w, 1e-30) * 0.5 + 0.5) * size;
        if (w > 0.0 && all(greaterThan(at, vec2(-1.5))) && all(lessThan(at, vec2(size + 1.5)))) {
            found_view[found] = k;
            found_at[found] = at;
            ++found;
        }
    }
    vec3 E = vec3(0.0);
    int rows = textureSize(u_vpl_texels, 0).y / 3;
    for (int m = 0; m < found; ++m) {
        vec4 tile = texelFetch(u_vpl_views, ivec2(4, found_view[m]), 0);
        ivec2 size = ivec2(int(tile.z));
        // the 4 x 4 texels whose centres are nearest P's projection
        ivec2 base = ivec2(floor(found_at[m] - 0.5)) - (NEAR_TEXELS - 1);
        for (int j = 0; j < 2 * NEAR_TEXELS; ++j) {
            for (int i = 0; i < 2 * NEAR_TEXELS; ++i) {
                ivec2 t = base + ivec2(i, j);
                vec2 window = near_window(vec2(t) + 0.5 - found_at[m]);
                bool inside = all(greaterThanEqual(t, ivec2(0))) && all(lessThan(t, size));
                ivec2 at = ivec2(tile.xy) + clamp(t, ivec2(0), size - 1);
                vec4 q = texelFetch(u_vpl_texels, at, 0);
                vec4 normal_flat = texelFetch(u_vpl_texels, at + ivec2(0, rows), 0);
                vec3 n_p = normal_flat.xyz;
                vec3 flux = texelFetch(u_vpl_texels, at + ivec2(0, 2 * rows), 0).rgb;
                float cos_p;
                float point = vpl_kernel(P, N, q, n_p, cos_p);
                vec3 d = P - q.xyz;
                float sides2 = dot(d, d) / max(q.w, 1e-30);
                float near = clamp((NEAR_FIELD * NEAR_FIELD - sides2) / (NEAR_FIELD * NEAR_FIELD - NEAR_FULL * NEAR_FULL),
                                   0.0, 1.0) * window.x * window.y;
                // a join fades in from facing planes (a thin wall's two faces) as its angle opens
                near *= clamp((dot(N, n_p) - NEAR_FACING) / NEAR_FADE, 0.0, 1.0);
                near *= normal_flat.w;  // a curved surface's texel is no square (flat_texels)
                float exact = vpl_square(q.xyz - P, N, n_p, max(q.w, 1e-30));
                E += inside && cos_p > 0.0 ? flux * (near * (exact - point)) : vec3(0.0);
            }
        }
    }
    return E;
}

// The specular lobe's share of the indirect light: none below SPECULAR_FROM (SSR reflects
// those lobes; its default max_roughness 0.6 fades out from 0.3), all of it from SPECULAR_FULL
#define SPECULAR_FROM 0.3
#define SPECULAR_FULL 0.6
uniform sampler2D u_vpl_brdf;  // the split sum's A, B and the diffuse's Fresnel loss C (gpu/brdf_lut.py)

// the direction a GGX lobe's reflection of diffuse surroundings comes from (between N and the
// mirror direction, nearer N as the lobe widens: Lagarde & de Rousiers 2014); N where the
// lobe takes no indirect light
vec3 specular_direction(vec3 N, vec3 V, float roughness) {
    if (BLINN_PHONG == 1 || roughness <= SPECULAR_FROM) return N;
    float s = (1.0 - roughness) * (sqrt(1.0 - roughness) + roughness);
    return normalize(mix(N, reflect(-V, N), s));
}

// The VPLs' irradiance at P of normal N, and in L_spec their mean radiance about D over N's
// hemisphere (the specular lobe's incident light, indirect_radiance): their irradiance on a
// receiver facing D from over N's horizon over that of a uniform radiance of 1, the clamped
// cosine about D over the hemisphere about N, pi (1 + N.D) / 2
vec3 indirect_irradiance(vec3 P, vec3 N, vec3 D, out vec3 L_spec) {
    vec3 E = vec3(0.0);
    vec3 E_spec = vec3(0.0);
    for (int i = 0; i < u_vpl_count; ++i) {
        float cos_p;
        vec4 q = vpl_position[i];
        float k = vpl_kernel(P, N, q, vpl_normal[i].xyz, cos_p);
        vec3 d = P - q.xyz;
        float d2 = dot(d, d);
        float cos_d = max(0.0, -dot(D, d));
        float k_spec = -dot(N, d) > 0.0 ? cos_p * cos_d / max(d2 * (PI * d2 + q.w), 1e-30) : 0.0;
        E += vpl_flux[i].rgb * k;
        E_spec += vpl_flux[i].rgb * k_spec;
    }
    L_spec = max(E_spec, vec3(0.0)) * (2.0 / (PI * max(1.0 + dot(N, D), 1e-3)));
    return max(E + near_field(P, N), vec3(0.0));
}

// The radiance the lobes reflect of irradiance E and of mean radiance L_spec about the
// specular's direction (indirect_irradiance), for a point prepared by prepare_shading: the
// diffuse with its Fresnel loss and the specular's split sum, as the domes' (common/ibl.glsl);
// under a uniform radiance L (L_spec = L, E = pi L) it reflects L times the lobes' directional
// albedo. Blinn-Phong: Lambert, no specular.
// In the split AOVs it is the `indirect` AOV, in the default light group (split_indirect).
vec3 indirect_radiance(Shading p, vec3 E, vec3 L_spec) {
#if BLINN_PHONG
    vec3 c = p.diffuse / PI * E;
#else
    vec3 lut = texture(u_vpl_brdf, vec2(p.n_dot_e, p.roughness)).rgb;
    vec3 diffuse = p.diffuse * E * ((1.0 - p.f0) - (p.f90 - p.f0) * lut.b);
    float rough = smoothstep(SPECULAR_FROM, SPECULAR_FULL, p.roughness);
    vec3 specular = rough * (p.f0 * lut.r + p.f90 * lut.g) * L_spec;
    vec3 c = p.occlusion * (diffuse + specular);
#endif
#if AOV_SPLITS
    split_indirect = c;
#endif
    return c;
}
#endif

// The indirect light of a forward-shaded point.
vec3 indirect_light(Shading p, vec3 P) {
#if INDIRECT
    vec3 L_spec;
    vec3 E = indirect_irradiance(P, p.N, specular_direction(p.N, p.V, p.roughness), L_spec);
    return indirect_radiance(p, E, L_spec);
#else
    return vec3(0.0);
#endif
}
