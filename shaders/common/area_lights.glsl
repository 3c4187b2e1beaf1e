// Area lights (RectLight, DiskLight, SphereLight, CylinderLight) as the integrals of
// common/ltc.glsl, their textures, and UsdLux ShapingAPI (docs/lights.md): scene.glsl's Light
// and LightDetail, brdf.glsl's Shading and AreaTerms.
#include "common/scene.glsl"
#include "common/brdf.glsl"
#include "common/ltc.glsl"

#ifndef BLINN_PHONG
#define BLINN_PHONG 0
#endif

uniform sampler2DArray u_light_textures;  // RectLight inputs:texture:file, one layer each
uniform sampler2DArray u_ies;             // IES profiles: theta 0..pi down, phi 0..2 pi across
uniform vec2 u_light_texture_size;        // texels across a light texture layer, its mip count

// A RectLight's texture where the direction F (from the shaded point, in the space where the
// rect has centre c and half axes u, v) meets it; the level of detail grows with the distance
// to its plane over its size, the spread of the lobe the lookup stands for.
vec3 rect_texture(float layer, vec3 F, vec3 c, vec3 u, vec3 v) {
    vec3 n = cross(u, v);
    float h = dot(c, n);
    float along = dot(F, n);
    vec3 hit = (abs(along) > 1e-30 ? F * (h / along) : c) - c;
    // coordinates of the hit in the (u, v) basis (not orthogonal in a lobe's cosine space)
    float uu = dot(u, u), uv = dot(u, v), vv = dot(v, v);
    float hu = dot(hit, u), hv = dot(hit, v);
    float det = max(uu * vv - uv * uv, 1e-30);
    vec2 st = clamp(vec2(vv * hu - uv * hv, uu * hv - uv * hu) / det, -1.0, 1.0) * 0.5 + 0.5;
    float distance = abs(h) * inversesqrt(max(dot(n, n), 1e-30));
    float lod = log2(max(distance * inversesqrt(sqrt(det)) * u_light_texture_size.x * 0.5, 1.0));
    return textureLod(u_light_textures, vec3(st, layer), min(lod, u_light_texture_size.y)).rgb;
}

// The tail of a lobe's linearly transformed cosine, corrected (docs/lights.md, "Grazing
// views"): the fitted cosine follows the lobe near its peak but not in its tail. At grazing
// views it keeps a broad tail towards the viewer's side, 5 to 200 x the lobe there, with the
// forward peak's Fresnel weight B / A (a softbox between the camera and the far floor); away
// from the mirror direction it falls off faster than GGX's long tail (a sphere light 60 degrees
// off a metal's highlight: up to 100 x below the lobe). Each magnitude is weighted by r, the
// true lobe over the LTC at the integral's representative direction (F, in cosine space,
// carried back by M), for A and for B (Schlick's weight at that direction). Where the light
// holds a tenth of the fitted lobe's mass (t.specular) or more, it covers the peak, where the
// fitted integral stands and a pointwise ratio would only undo the L1 fit: there r is taken
// through a dead zone, r (1 + r) below 1 and its mirror image r^2 / (1 + r) above, 1 for r in
// 0.62 .. 1.62; below that mass the weight moves to r itself.
vec2 ltc_tail_weights(Lobe lobe, vec3 F, float mass) {
    float len = length(F);
    if (len < 1e-30) return vec2(1.0);
    vec3 f = F / len;
    vec3 l = lobe.from_cosine * f;
    float l_len = length(l);
    l /= l_len;
    float density = max(f.z, 0.0) / PI * lobe.det_minv * l_len * l_len * l_len;
    float n_v = lobe.n_dot_v, n_l = max(l.z, 0.0);
    vec3 V = vec3(sqrt(max(1.0 - n_v * n_v, 0.0)), 0.0, n_v);  // the tangent frame's view
    vec3 H = normalize(V + l);
    // the lobe the table is fitted to: D without Storm's epsilon (ab_fitted has none either)
    float alpha = lobe.roughness * lobe.roughness, alpha2 = alpha * alpha;
    float cos2 = H.z * H.z;
    float denom_d = (1.0 - cos2) + cos2 * alpha2;
    float D = alpha2 / (PI * denom_d * denom_d);
    float denom = 4.0 * n_l * n_v + LOBE_EPSILON;
    float g = denom > 0.0 ? D * smith_schlick(lobe.roughness, n_l, n_v) / denom * n_l : 0.0;
    vec2 fitted = lobe.ab_fitted * density;
    vec2 lobe_here = vec2(g, g * schlick_fresnel(max(dot(V, H), 0.0)));
    vec2 ratio = lobe_here / max(fitted, vec2(1e-30));
    vec2 dead_zone = mix(min(ratio * (1.0 + ratio), vec2(1.0)),
                         max(ratio * ratio / (1.0 + ratio), vec2(1.0)), greaterThan(ratio, vec2(1.0)));
    return mix(ratio, dead_zone, clamp(mass * 10.0, 0.0, 1.0));
}

// The direction a cap's clamped integral comes from (for ltc_tail_weights): its centre's, or
// where the cap crosses the horizon, the middle of its part above (from the horizon to its top
// edge), where the fitted cosine is not 0.
vec3 cap_representative(vec3 F) {
    float len = length(F);
    if (len < 1e-30) return F;
    vec3 f = F / len;
    // above the horizon: the elevation is at least the half angle, compared by their sines
    // (asin rises with its argument), so a cap clear of it costs no asin
    float sin_half = sqrt(min(len, 1.0));
    if (f.z >= sin_half) return f;
    float half_angle = asin(sin_half);
    float elevation = asin(clamp(f.z, -1.0, 1.0));
    float mid = 0.5 * (elevation + half_angle);
    float across = length(f.xy);
    vec2 xy = across > 1e-6 ? f.xy / across : vec2(1.0, 0.0);
    return vec3(xy * cos(mid), sin(mid));
}

// A CylinderLight's end rims (docs/lights.md, "A CylinderLight's outline"). The side's part
// that faces P (every point of it is seen: the tube is convex) is outlined by the silhouette
// rectangle's long edges and, at each end, the rim's arc facing P between the tangent points,
// where the rectangle has the chord. Seen from P the side is the rectangle plus each end's
// circular segment between chord and arc, or minus it where P is beyond that end (the segment
// then faces P and hides what the rectangle holds behind it): one ray enters and leaves the
// solid these four faces bound. Each segment is a polygon of m(rho) arc steps, rho the rim's
// angular radius from P: 3 + 6 rho of them, 3 to 8 (16 with quality: reference), which keeps
// the tube within 0.4 % of its surface integral (docs/lights.md).
struct TubeEnds {
    vec3 centre0, centre1;  // the rims' centres, from P
    vec3 e1, e2;            // the rims' radius vectors towards P (t = 0) and across
    float phi0;             // the tangent points' angle from e1
    vec2 scale;             // tube_rim_scale of each end
    vec2 sign;              // +1 adds the segment, -1 (P beyond that end) takes it away
    ivec2 steps;
};

int tube_rim_steps(vec3 centre, float r) {
#ifdef QUALITY_REFERENCE
    return 16;
#endif
    float rho = r * inversesqrt(max(dot(centre, centre), 1e-30));
    return int(clamp(ceil(3.0 + 6.0 * rho), 3.0, 8.0));
}

// c: the tube's centre from P, a its unit axis, n the unit direction from the axis to P, d P's
// distance from the axis (> r).
TubeEnds tube_ends(vec3 c, vec3 a, float half_length, vec3 n, float d, float r) {
    TubeEnds e;
    e.centre0 = c - a * half_length;
    e.centre1 = c + a * half_length;
    e.e1 = n * r;
    e.e2 = cross(a, n) * r;
    e.phi0 = acos(clamp(r / d, 0.0, 1.0));
    e.sign = vec2(dot(e.centre0, a) > 0.0 ? -1.0 : 1.0, dot(e.centre1, a) < 0.0 ? -1.0 : 1.0);
    e.steps = ivec2(tube_rim_steps(e.centre0, r), tube_rim_steps(e.centre1, r));
    e.scale = vec2(tube_rim_scale(e.phi0, e.steps.x), tube_rim_scale(e.phi0, e.steps.y));
    return e;
}

// The two segments' clamped integral (signed) above n.x = 0 in the space M carries them to
// (identity: world space; a lobe's to_cosine), added to the rectangle's integral and F.
void add_tube_ends(TubeEnds e, mat3 M, vec3 n, inout float integral, inout vec3 F) {
    vec3 e1 = M * e.e1, e2 = M * e.e2;
    vec3 F0, F1;
    float z0 = segment_clamped(M * e.centre0, e1, e2, e.phi0, e.scale.x, e.steps.x, n, F0);
    float z1 = segment_clamped(M * e.centre1, e1, e2, e.phi0, e.scale.y, e.steps.y, n, F1);
    integral = max(integral + e.sign.x * z0 + e.sign.y * z1, 0.0);
    F += e.sign.x * F0 + e.sign.y * F1;
}

// Whether a cylinder's silhouette rectangle C +- U +- V is small enough for quality: fast's
// first-order term (parallelogram_clamped): there the ends' segments cancel to first order
// (seen from afar the side projects to the rectangle's 2 r x length), so they are left out.
bool tube_is_small(vec3 C, vec3 U, vec3 V) {
#ifndef QUALITY_REFERENCE
    return light_smallness(C, U, V) < SMALL_LIGHT;
#endif
    return false;
}

// The integrals of one area light at P (every vector relative to P). BLINN_PHONG needs only
// the diffuse's.
AreaTerms area_light(Shading p, vec3 P, Light light, int index) {
    AreaTerms t;
    t.diffuse = 0.0;
    t.unclipped = 0.0;
    t.specular = 0.0;
    t.coat = 0.0;
    t.specular_ab = vec2(1.0);
    t.coat_ab = vec2(1.0);
    t.L = p.N;
    t.tint_diffuse = vec3(1.0);
    t.tint_specular = vec3(1.0);
    int kind = light_kind(light);
    vec3 c = light.position_kind.xyz - P;
    vec3 u = light.axis_u_extent.xyz, v = vec3(0.0);
    vec3 axis = light.direction_radius.xyz;
    float r = light.direction_radius.w;
    vec3 Fd = vec3(0.0);
    mat3 Mb = p.base.to_cosine, Mc = p.coat_lobe.to_cosine;
    vec3 Fs = vec3(0.0), Fc = vec3(0.0);
    if (HAS_PATH(PATH_SPHERE) && kind == LIGHT_SPHERE) {
        // inside the sphere the distance is held at the radius (just outside), where the
        // sphere fills the half of the directions around its centre's: continuous across it
        float d2 = max(dot(c, c), r * r * 1.000001);
        c *= sqrt(d2 / max(dot(c, c), 1e-30));
        // the sphere as the disk of its silhouette (the circle where the tangent cone touches
        // it), facing P: the same solid angle, so exact for any lobe
        float sin2 = r * r / d2;
        vec3 ch = normalize(c);
        Fd = ch * sin2;
#if !BLINN_PHONG
        vec3 t1 = normalize(abs(ch.x) < 0.9 ? cross(ch, vec3(1.0, 0.0, 0.0)) : cross(ch, vec3(0.0, 1.0, 0.0)));
        vec3 t2 = cross(ch, t1);
        float rho = r * sqrt(1.0 - sin2);
        vec3 centre = c * (1.0 - sin2);
        Fs = ellipse_form_factor_fast(Mb * centre, Mb * (t1 * rho), Mb * (t2 * rho));
        if (HAS_PATH(PATH_COAT) && p.coat > 0.0) {
            Fc = ellipse_form_factor_fast(Mc * centre, Mc * (t1 * rho), Mc * (t2 * rho));
        }
#endif
    }
    if (HAS_PATH(PATH_RECT | PATH_DISK | PATH_CYLINDER) && kind != LIGHT_SPHERE) {
        if (kind != LIGHT_CYLINDER && dot(c, axis) >= 0.0) return t;  // behind a one-sided light
        vec4 v_texture = light_details[index].axis_v_texture;
        v = v_texture.xyz;
        TubeEnds ends;
        if (HAS_PATH(PATH_CYLINDER) && kind == LIGHT_CYLINDER) {
            // the cylinder as the rectangle of its silhouette facing P (between the two lines
            // where the tangent planes from P touch it, its length long) and its ends' segments
            float half_length = length(u);
            vec3 a = u / max(half_length, 1e-30);
            vec3 w = -c - a * dot(-c, a);  // from the axis to P, across it
            float d = length(w);
            if (d <= r) return t;  // inside the (infinite) cylinder: its outside faces away
            vec3 n = w / d;
            ends = tube_ends(c, a, half_length, n, d, r);
            c += n * (r * r / d);
            v = cross(a, n) * (r * sqrt(1.0 - r * r / (d * d)));
        }
        if (HAS_PATH(PATH_DISK) && kind == LIGHT_DISK) {
            Fd = ellipse_form_factor_fast(c, u, v);
#if !BLINN_PHONG
            Fs = ellipse_form_factor_fast(Mb * c, Mb * u, Mb * v);
            if (HAS_PATH(PATH_COAT) && p.coat > 0.0) Fc = ellipse_form_factor_fast(Mc * c, Mc * u, Mc * v);
#endif
        }
        if (HAS_PATH(PATH_RECT | PATH_CYLINDER) && kind != LIGHT_DISK) {
            // quads are clipped to the horizon exactly (area lights are often large)
            const vec3 Z = vec3(0.0, 0.0, 1.0);
            t.diffuse = parallelogram_clamped(c, u, v, p.N, Fd);
#if !BLINN_PHONG
            t.specular = parallelogram_clamped(Mb * c, Mb * u, Mb * v, Z, Fs);
            if (HAS_PATH(PATH_COAT) && p.coat > 0.0) t.coat = parallelogram_clamped(Mc * c, Mc * u, Mc * v, Z, Fc);
#endif
            if (HAS_PATH(PATH_CYLINDER) && kind == LIGHT_CYLINDER) {
                if (!tube_is_small(c, u, v)) add_tube_ends(ends, mat3(1.0), p.N, t.diffuse, Fd);
#if !BLINN_PHONG
                if (!tube_is_small(Mb * c, Mb * u, Mb * v)) add_tube_ends(ends, Mb, Z, t.specular, Fs);
                if (HAS_PATH(PATH_COAT) && p.coat > 0.0 && !tube_is_small(Mc * c, Mc * u, Mc * v)) {
                    add_tube_ends(ends, Mc, Z, t.coat, Fc);
                }
#endif
            }
        }
        float layer = v_texture.w;
        if (HAS_PATH(PATH_RECT_TEXTURE) && kind == LIGHT_RECT && layer >= 0.0) {
            t.tint_diffuse = rect_texture(layer, Fd, c, u, v);
#if !BLINN_PHONG
            t.tint_specular = rect_texture(layer, Fs, Mb * c, Mb * u, Mb * v);
#endif
        }
    }
    t.unclipped = length(Fd);
    t.L = t.unclipped > 0.0 ? Fd / t.unclipped : p.N;
    if ((HAS_PATH(PATH_SPHERE) && kind == LIGHT_SPHERE) || (HAS_PATH(PATH_DISK) && kind == LIGHT_DISK)) {
        // ellipses: the cap's horizon
        t.diffuse = horizon_clamped(Fd, dot(Fd, p.N));
#if !BLINN_PHONG
        t.specular = horizon_clamped(Fs, Fs.z);
        t.coat = HAS_PATH(PATH_COAT) && p.coat > 0.0 ? horizon_clamped(Fc, Fc.z) : 0.0;
#endif
    }
#if !BLINN_PHONG
    bool cap = (HAS_PATH(PATH_SPHERE) && kind == LIGHT_SPHERE) || (HAS_PATH(PATH_DISK) && kind == LIGHT_DISK);
    if (t.specular > 0.0) t.specular_ab = ltc_tail_weights(p.base, cap ? cap_representative(Fs) : Fs, t.specular);
    if (HAS_PATH(PATH_COAT) && t.coat > 0.0) t.coat_ab = ltc_tail_weights(p.coat_lobe, cap ? cap_representative(Fc) : Fc, t.coat);
#endif
    return t;
}

// The variance of the emission angle theta (from the light's axis a) over an area light's
// points, seen from distance d along the unit e (from its centre to the shaded point): a point
// q of a flat light moved by dq in its plane turns theta by -cos(theta) (e_perp . dq) / d, with
// e_perp e's part across a; a disk's points spread along a line with variance |extent|^2 / 4,
// a rect's with / 3 (its half axes' projections u.x, v.x), a sphere's silhouette across e by
// r^2 / 4 (docs/lights.md, "ShapingAPI").
float emission_angle_variance(Light light, LightDetail detail, vec3 e, float d, float cos_off) {
    int kind = light_kind(light);
    vec3 a = light.direction_radius.xyz;
    float r = light.direction_radius.w;
    if (kind == LIGHT_SPHERE) return r * r / (4.0 * d * d);
    if (kind != LIGHT_DISK && kind != LIGHT_RECT) return 0.0;
    vec3 u = light.axis_u_extent.xyz, v = detail.axis_v_texture.xyz;
    vec3 across = e - a * cos_off;
    float len = length(across);
    across = len > 1e-6 ? across / len : normalize(u);  // on the axis: any direction in the plane
    float x = dot(across, u), y = dot(across, v);
    return cos_off * cos_off * (x * x + y * y) / (d * d) * (kind == LIGHT_DISK ? 0.25 : 1.0 / 3.0);
}

// UsdLux ShapingAPI for the emission direction e (unit, world space, from the light's centre
// towards the shaded point, at distance d): focus with its tint, the cone with its softness,
// the IES profile. The cone applies per point of an area light, as UsdLux's reference does: its
// edge, 1 - smoothstep over the softness, is widened by the spread of the emission angles over
// the light's points (matching variances: smoothstep's ramp of width w has w^2 / 20). Focus and
// IES are taken at the centre's direction (docs/lights.md).
vec3 light_shaping(Light light, LightDetail detail, vec3 e, float d) {
    vec4 s = detail.cone_focus_ies;
    float cos_off = clamp(dot(e, light.direction_radius.xyz), -1.0, 1.0);
    vec3 f = vec3(1.0);
    if (s.z > 0.0) {
        float focus = pow(abs(cos_off), s.z);
        f = mix(detail.focus_tint_scale.rgb, vec3(1.0), focus);
    }
    float theta = acos(cos_off);
    if (s.x < PI + 0.5) {
        float spread2 = HAS_PATH(PATH_AREA) ? emission_angle_variance(light, detail, e, d, cos_off) : 0.0;
        float ramp = s.x - s.y, mid = 0.5 * (s.x + s.y);
        float width = sqrt(ramp * ramp + 20.0 * spread2);
        float cone = width > 0.0 ? 1.0 - smoothstep(mid - 0.5 * width, mid + 0.5 * width, theta)
                                 : (theta > s.x ? 0.0 : 1.0);
        f *= cone;
    }
    if (HAS_PATH(PATH_IES) && s.w >= 0.0) {
        vec3 x = light.axis_u_extent.xyz, y = detail.axis_v_texture.xyz;
        float lx = length(x), ly = length(y);
        float phi = lx > 0.0 && ly > 0.0 ? atan(dot(e, y) / ly, dot(e, x) / lx) : 0.0;
        phi = phi < 0.0 ? phi + 2.0 * PI : phi;
        float scale = detail.focus_tint_scale.w;
        float theta_ies = scale > 0.0 ? theta / scale : scale < 0.0 ? (theta - PI) / -scale + PI : theta;
        vec3 size = vec3(textureSize(u_ies, 0));
        vec2 uv = vec2(phi / (2.0 * PI) * size.x + 0.5, clamp(theta_ies / PI, 0.0, 1.0) * (size.y - 1.0) + 0.5)
                / size.xy;
        f *= texture(u_ies, vec3(uv, s.w)).r * detail.weights.z;
    }
    return f;
}
