// Linearly transformed cosines (Heitz, Dupuy, Hill & Neubelt 2016) fitted to UsdPreviewSurface's
// specular lobe by tools/fit_ltc.py (the specification's lobe, or Storm's with SPECULAR_STORM:
// usdrender/gpu/light_textures.py binds the program's table), and the form-factor integrals
// they need (docs/lights.md). A light's solid angle is carried into the lobe's "cosine space"
// by M^-1; there its clamped-cosine integral is the lobe's integral over the light.
//
// u_ltc layer 0: M^-1 / M^-1[1][1] as (m00, m02, m20, m22) in the frame (T1, T2, N) with the
// view in the T1-N plane; layer 1: (A, B), the lobe's integral without and with the Schlick
// weight (1 - v.h)^5, so that Fresnel integrates as f0 A + (f90 - f0) B. Rows: roughness from
// u_ltc_grid.y to 1; columns: sqrt(1 - n.v).
#include "common/constants.glsl"

uniform sampler2DArray u_ltc;
uniform vec2 u_ltc_grid;  // table size, smallest roughness fitted
uniform bool u_area_lights;  // the scene has area lights (else the lobes are not looked up)

struct Lobe {
    mat3 to_cosine;  // world -> the lobe's cosine space (M^-1 times the tangent frame)
    vec2 ab;         // (A, B), Storm's epsilon in D included (SPECULAR_STORM)
    // for the tail's correction (area_lights.glsl, ltc_tail_weights): the cosine space back to
    // the tangent frame (M), det M^-1, the table's (A, B), n.v and the roughness fitted
    mat3 from_cosine;
    float det_minv;
    vec2 ab_fitted;
    float n_dot_v;
    float roughness;
};

// The lobe of roughness r (already clamped to Storm's 0.001) for normal N and view V.
Lobe ltc_lobe(vec3 N, vec3 V, float n_dot_v, float r) {
    vec3 T1 = V - N * dot(N, V);
    float len = length(T1);
    // at normal incidence the lobe is symmetric about N: any tangent will do
    T1 = len > 1e-6 ? T1 / len : normalize(abs(N.x) < 0.9 ? cross(N, vec3(1.0, 0.0, 0.0))
                                                          : cross(N, vec3(0.0, 1.0, 0.0)));
    vec3 T2 = cross(N, T1);
    float size = u_ltc_grid.x;
    vec2 uv = vec2(sqrt(max(1.0 - n_dot_v, 0.0)),
                   clamp((r - u_ltc_grid.y) / (1.0 - u_ltc_grid.y), 0.0, 1.0));
    uv = (uv * (size - 1.0) + 0.5) / size;
    vec4 m = texture(u_ltc, vec3(uv, 0.0));
    vec2 ab = texture(u_ltc, vec3(uv, 1.0)).xy;
    mat3 minv = mat3(vec3(m.x, 0.0, m.z), vec3(0.0, 1.0, 0.0), vec3(m.y, 0.0, m.w));
    Lobe lobe;
    lobe.to_cosine = minv * transpose(mat3(T1, T2, N));
    // Storm's D is (alpha^2 + epsilon) / (pi denom^2): the fitted GGX lobe times this factor
    // (1 with the specification's lobe, whose epsilon is 0)
    float alpha2 = r * r * r * r;
    lobe.ab = ab * (1.0 + LOBE_EPSILON / alpha2);
    float det = m.x * m.w - m.y * m.z;
    lobe.from_cosine = mat3(vec3(m.w, 0.0, -m.z), vec3(0.0, det, 0.0), vec3(-m.y, 0.0, m.x)) / det;
    lobe.det_minv = det;
    lobe.ab_fitted = ab;
    lobe.n_dot_v = n_dot_v;
    lobe.roughness = max(r, u_ltc_grid.y);
    return lobe;
}

// theta / sin(theta) of the arc between unit vectors of cosine x, by Hill & Heitz's rational
// fit (2016) on [0, pi / 2] and the identity theta / sin = pi / sin - (pi - theta) / sin beyond:
// within 1.5e-6 of it (relative, the largest over 2 million cosines in [-1, 1]), without the
// atan and the length that cost a quad a third of its integral on llvmpipe (docs/lights.md,
// "Cost"). The vector form factor of a polygon, (1 / 2 pi) times a sum of such arcs, is then
// within 1.5e-6 times its perimeter angle over 2 pi: 1.5e-6 absolute at most (a convex
// spherical polygon's perimeter is at most 2 pi).
float arc_angle_over_sine(float x) {
    float y = abs(x);
    float fit = 2.0 * PI * (0.8543985 + (0.4965155 + 0.0145206 * y) * y) / (3.4175940 + (4.1616724 + y) * y);
    return x > 0.0 ? fit : PI * inversesqrt(max(1.0 - x * x, 1e-7)) - fit;
}

// Vector form factor of the great-circle arc a -> b (unit vectors): its cross product scaled
// to the arc's angle; quality: reference takes the angle by atan, exact for short arcs (far
// lights) too, quality: fast by arc_angle_over_sine.
vec3 arc_form_factor(vec3 a, vec3 b) {
#ifndef QUALITY_REFERENCE
    return cross(a, b) * arc_angle_over_sine(dot(a, b));
#endif
    vec3 c = cross(a, b);
    float s = length(c);
    return s > 1e-20 ? c * (atan(s, dot(a, b)) / s) : vec3(0.0);
}

// Vector form factor (1/pi) int w dw of the quad q0..q3 (seen from the origin), unclipped,
// pointing towards the quad.
vec3 quad_form_factor(vec3 q0, vec3 q1, vec3 q2, vec3 q3) {
    q0 = normalize(q0);
    q1 = normalize(q1);
    q2 = normalize(q2);
    q3 = normalize(q3);
    vec3 F = arc_form_factor(q0, q1) + arc_form_factor(q1, q2) + arc_form_factor(q2, q3)
           + arc_form_factor(q3, q0);
    F *= 0.5 / PI;
    return dot(F, q0 + q2) < 0.0 ? -F : F;
}

// An edge a -> b of a convex polygon clipped to the half-space above n.x = 0 (h: the heights
// of a and b): its arc, and where it leaves or enters the half-space.
vec3 clipped_arc(vec3 a, vec3 b, float ha, float hb, inout vec3 leave, inout vec3 enter) {
    if (ha < 0.0 && hb < 0.0) return vec3(0.0);
    if (ha >= 0.0 && hb >= 0.0) return arc_form_factor(normalize(a), normalize(b));
    vec3 x = normalize(mix(a, b, ha / (ha - hb)));
    if (ha >= 0.0) {
        leave = x;
        return arc_form_factor(normalize(a), x);
    }
    enter = x;
    return arc_form_factor(x, normalize(b));
}

// The quad's clamped-cosine integral above the plane n.x = 0 (the horizon: N in world space,
// +z in a lobe's cosine space), exact: a quad crossing the plane is clipped to it, its edges
// cut where they cross and closed along the horizon from where it leaves to where it enters
// (no arrays: llvmpipe spills dynamically indexed ones, slowing the whole light loop).
// F: the vector form factor of what is above.
float quad_clamped(vec3 q0, vec3 q1, vec3 q2, vec3 q3, vec3 n, out vec3 F) {
    vec4 h = vec4(dot(q0, n), dot(q1, n), dot(q2, n), dot(q3, n));
    if (all(lessThanEqual(h, vec4(0.0)))) {
        F = vec3(0.0);
        return 0.0;
    }
    if (all(greaterThanEqual(h, vec4(0.0)))) {
        F = quad_form_factor(q0, q1, q2, q3);
        return max(dot(F, n), 0.0);
    }
    vec3 leave = vec3(0.0), enter = vec3(0.0);
    F = clipped_arc(q0, q1, h.x, h.y, leave, enter) + clipped_arc(q1, q2, h.y, h.z, leave, enter)
      + clipped_arc(q2, q3, h.z, h.w, leave, enter) + clipped_arc(q3, q0, h.w, h.x, leave, enter);
    F = (F + arc_form_factor(leave, enter)) * (0.5 / PI);
    float z = dot(F, n);
    if (z < 0.0) {  // wound the other way round as seen from the origin
        F = -F;
        z = -z;
    }
    return z;
}

// A circular segment's clamped-cosine integral above the plane n.x = 0 (as quad_clamped), the
// part of the circle ce + rho (cos t e1 + sin t e2) between its chord at t = +-phi0 and its arc
// through t = 0 (a CylinderLight's end rim: area_lights.glsl, tube_ends): the convex polygon of
// the chord's ends and m - 1 points of the arc between them, those at the radius scale s that
// gives the polygon the segment's area (tube_rim_scale). Its edges are clipped as a quad's, in a
// loop that keeps only the previous vertex (no arrays). F: the vector form factor above.
float segment_clamped(vec3 ce, vec3 e1, vec3 e2, float phi0, float s, int m, vec3 n, out vec3 F) {
    float step_angle = 2.0 * phi0 / float(m);
    vec3 first = ce + cos(phi0) * e1 - sin(phi0) * e2;
    vec3 a = first;
    float ha = dot(a, n);
    vec3 leave = vec3(0.0), enter = vec3(0.0);
    F = vec3(0.0);
    bool crosses = false;
    for (int i = 1; i <= m; ++i) {
        float t = -phi0 + float(i) * step_angle;
        float rho = i == m ? 1.0 : s;
        vec3 b = ce + rho * (cos(t) * e1 + sin(t) * e2);
        float hb = dot(b, n);
        crosses = crosses || (ha < 0.0) != (hb < 0.0);
        F += clipped_arc(a, b, ha, hb, leave, enter);
        a = b;
        ha = hb;
    }
    float h0 = dot(first, n);
    crosses = crosses || (ha < 0.0) != (h0 < 0.0);
    F += clipped_arc(a, first, ha, h0, leave, enter);
    if (crosses) F += arc_form_factor(leave, enter);
    F *= 0.5 / PI;
    float z = dot(F, n);
    if (z < 0.0) {  // wound the other way round as seen from the origin
        F = -F;
        z = -z;
    }
    return z;
}

// The radius scale of segment_clamped's m - 1 arc points for which its polygon has the
// circular segment's area: with the chord's ends on the circle and the others at s times its
// radius, the polygon's area over rho^2 is (2 s + (m - 2) s^2) sin(h) / 2 - sin(2 phi0) / 2 for
// steps h = 2 phi0 / m, the segment's phi0 - sin(2 phi0) / 2; equal when
// (m - 2) s^2 + 2 s = m h / sin(h) (a linear map keeps the ratio of areas, so the same s serves
// every lobe's cosine space).
float tube_rim_scale(float phi0, int m) {
    float h = 2.0 * phi0 / float(m);
    float q = float(m) * (h > 1e-4 ? h / sin(h) : 1.0 + h * h / 6.0);
    return q / (1.0 + sqrt(1.0 + float(m - 2) * q));
}

// Vector form factor of the ellipse C + cos(t) V1 + sin(t) V2 (seen from the origin), exact:
// the cone through it is the quadric of K^-1 = V1 V1^T + V2 V2^T - C C^T, whose one negative
// eigenvalue -m3 has the cone's axis for eigenvector, and whose others m1, m2 give its
// half-angle tangents a^2 = m1 / m3, b^2 = m2 / m3; the form factor of an elliptic cone is
// its axis times a b / sqrt((1 + a^2)(1 + b^2)) (docs/lights.md).
vec3 ellipse_form_factor(vec3 C, vec3 V1, vec3 V2) {
    float s = inversesqrt(max(dot(C, C), max(dot(V1, V1), dot(V2, V2))));
    C *= s;
    V1 *= s;
    V2 *= s;
    vec3 x12 = cross(V1, V2), x1c = cross(V1, C), x2c = cross(V2, C);
    float tr = dot(V1, V1) + dot(V2, V2) - dot(C, C);
    float m2 = dot(x12, x12) - dot(x1c, x1c) - dot(x2c, x2c);
    float det_b = dot(x12, C);
    float det = -det_b * det_b;
    // the negative root of mu^3 - tr mu^2 + m2 mu - det: Newton from -|C|^2, below it, where
    // the cubic is increasing and concave, so the steps climb to the root without passing it
    float mu = -dot(C, C);
    for (int i = 0; i < 8; ++i) {
        float p = ((mu - tr) * mu + m2) * mu - det;
        float dp = (3.0 * mu - 2.0 * tr) * mu + m2;
        mu -= p / dp;
    }
    float a3 = max(-mu, 1e-20);
    float prod12 = det_b * det_b / a3;  // m1 m2 from det(B)^2 = m1 m2 m3: no cancellation
    float sum12 = tr + a3;
    float F2 = prod12 / (a3 * a3 + a3 * sum12 + prod12);
    // the axis: the null vector of K^-1 + a3 I, from the largest cross product of its rows
    mat3 A = outerProduct(V1, V1) + outerProduct(V2, V2) - outerProduct(C, C) + mat3(a3);
    vec3 e0 = cross(A[0], A[1]), e1 = cross(A[1], A[2]), e2 = cross(A[2], A[0]);
    vec3 e = dot(e0, e0) > dot(e1, e1) ? e0 : e1;
    e = dot(e, e) > dot(e2, e2) ? e : e2;
    e *= inversesqrt(max(dot(e, e), 1e-38));
    return (dot(e, C) < 0.0 ? -e : e) * sqrt(max(F2, 0.0));
}

// Small lights (docs/lights.md, "Small lights"): a flat light of centre C and half axes V1, V2
// (an ellipse, or a parallelogram of corners C +- V1 +- V2) seen from the origin has
// smallness s2 = (|V1|^2 + |V2|^2) / |C|^2. Its vector form factor is then its first-order
// term, C's direction times the projected area over pi |C|^2, within 0.75 s2 of its facing
// value |area| / (pi |C|^2). Below SMALL_LIGHT that is under 0.75 / 512 = 1.5e-3 of the
// light's facing term, less than half an 8-bit step (2e-3), so quality: fast takes it there.
const float SMALL_LIGHT = 1.0 / 512.0;

float light_smallness(vec3 C, vec3 V1, vec3 V2) {
    return (dot(V1, V1) + dot(V2, V2)) / max(dot(C, C), 1e-30);
}

// The first-order vector form factor of a flat light of centre C and area vector a (normal
// times area over pi, either way round), pointing towards the light.
vec3 small_form_factor(vec3 C, vec3 a) {
    float inv_d2 = 1.0 / max(dot(C, C), 1e-30);
    vec3 Ch = C * sqrt(inv_d2);
    return Ch * (abs(dot(a, Ch)) * inv_d2);
}

// ellipse_form_factor, by its first-order term where the ellipse is small (quality: fast).
vec3 ellipse_form_factor_fast(vec3 C, vec3 V1, vec3 V2) {
#ifndef QUALITY_REFERENCE
    if (light_smallness(C, V1, V2) < SMALL_LIGHT) return small_form_factor(C, cross(V1, V2));
#endif
    return ellipse_form_factor(C, V1, V2);
}

// quad_clamped of the parallelogram C +- U +- V; with quality: fast, by its first-order term
// where it is small and wholly above the plane n.x = 0 (crossing it, the exact clipping).
float parallelogram_clamped(vec3 C, vec3 U, vec3 V, vec3 n, out vec3 F) {
#ifndef QUALITY_REFERENCE
    if (light_smallness(C, U, V) < SMALL_LIGHT && dot(C, n) > abs(dot(U, n)) + abs(dot(V, n))) {
        F = small_form_factor(C, cross(U, V) * (4.0 / PI));
        return dot(F, n);
    }
#endif
    return quad_clamped(C - U - V, C + U - V, C + U + V, C - U + V, n, F);
}

// Clamped-cosine integral (1/pi) int max(cos, 0) dw of the light whose vector form factor is
// F, with z = F's component along the normal: exact when the light is above the horizon, and
// for a light crossing it, that of the spherical cap with the same vector form factor (Hill &
// Heitz 2016's horizon approximation, exact for spheres; Snyder 1996's cap formula).
float horizon_clamped(vec3 F, float z) {
    float sin2 = length(F);
    if (sin2 < 1e-30) return 0.0;
    float c = clamp(z / sin2, -1.0, 1.0);
    sin2 = min(sin2, 0.999999);
    if (c * c > sin2) return max(c * sin2, 0.0);
    float sin_w = sqrt(max(1.0 - c * c, 1e-12));
    float x = sqrt(1.0 / sin2 - 1.0);
    float y = clamp(-x * c / sin_w, -1.0, 1.0);
    float t = sin_w * sqrt(1.0 - y * y);
    return max(((c * acos(y) - x * t) * sin2 + atan(t, x)) / PI, 0.0);
}
