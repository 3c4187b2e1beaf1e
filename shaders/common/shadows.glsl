// Shadow-map lookups shared by every lighting mode, forward and transparent (docs/lights.md,
// "Shadows"). Maps are depth only; shadow_gather turns their window depths into the caster's
// distance from the light in world units: along the light's direction for a distant light's
// cascades, from the light's centre for perspective maps and cube faces. Records are packed by
// usdrender/gpu/shadow_maps.py; a light's LightDetail weights.w indexes its ShadowLight, and
// only lights flagged LIGHT_SHADOWED read one.
// Filtering is PCSS (Fernando 2005): a blocker search, then a PCF kernel (a box, a disc for
// round lights) as wide as the penumbra the light's size casts from the blockers' depth; both
// take their taps on a lattice fixed in the map (shadow_lattice), each a textureGather compared
// against the receiver's plane (receiver-plane depth bias), bilinearly weighted. A tube's
// casters are back-projected onto it instead (tube_back_projected), in programs compiled with
// TUBE_SHADOWS 1: only for scenes with a shadowed CylinderLight, since its code slowed the
// light loop of every other scene (docs/lights.md, "A CylinderLight's shadows").
#include "common/scene.glsl"

#ifndef TUBE_SHADOWS
#define TUBE_SHADOWS 0
#endif

struct ShadowLight {
    vec4 maps;     // x: first ShadowMap, y: map count, z: 0 cascades, 1 perspective, 2 cube,
                   // w: 1 filters over a disc (round lights), 0 over a box (rect lights)
    vec4 size;     // xy: penumbra size: tan(half angle) (distant), world half sizes along the
                   // map's axes (others)
    vec4 color;    // rgb: shadow:color
    vec4 falloff;  // x: shadow:distance (<= 0: none), y: shadow:falloff (<= 0: none), z: gamma,
                   // w: the light's index in the Lights buffer
};
// SHADOW_RECORDS_UNIFORM 1: the records in uniform blocks, for a program whose every pixel
// reads the same record in turn (shaders/shadow_mask.frag), which llvmpipe then loads once for
// all its lanes instead of once per lane; the plan must fit (usdrender/gpu/shadow_maps.py)
#ifndef SHADOW_RECORDS_UNIFORM
#define SHADOW_RECORDS_UNIFORM 0
#endif
const int MAX_UNIFORM_SHADOW_LIGHTS = 256;  // ShadowSettings.budget's bound: 16 KiB
const int MAX_UNIFORM_SHADOW_MAPS = 512;    // 64 KiB, the smallest uniform block GL allows
#if SHADOW_RECORDS_UNIFORM
layout(std140, binding = BINDING_SHADOW_LIGHTS) uniform ShadowLights {
    ShadowLight shadow_lights[MAX_UNIFORM_SHADOW_LIGHTS];
};
#else
layout(std430, binding = BINDING_SHADOW_LIGHTS) readonly buffer ShadowLights {
    ShadowLight shadow_lights[];
};
#endif
struct ShadowMap {
    mat4 view_projection;  // world to the map's clip space
    vec4 right_layer;      // xyz: the map's x axis (world), w: layer in its array
    vec4 up_scale;         // xyz: the map's y axis, w: map size / array size
    vec4 info;             // x: size in texels, y: texel (world, or per unit distance),
                           // z: 1 orthographic, w: the depth an orthographic map spans
    vec4 linear;           // xy: window depth z to distance: ortho x + y z, else x / (z + y)
                           // along the map's axis; z: tan of a perspective map's half angle
};
#if SHADOW_RECORDS_UNIFORM
layout(std140, binding = BINDING_SHADOW_MAPS) uniform ShadowMaps {
    ShadowMap shadow_maps[MAX_UNIFORM_SHADOW_MAPS];
};
#else
layout(std430, binding = BINDING_SHADOW_MAPS) readonly buffer ShadowMaps {
    ShadowMap shadow_maps[];
};
#endif
uniform sampler2DArray u_shadow_maps;   // cascades and perspective maps
uniform sampler2DArray u_shadow_cubes;  // cube faces, six layers per light (+X -X +Y -Y +Z -Z)

const float SHADOW_NORMAL_OFFSET = 1.5;  // texels along the normal at grazing light (Holbert)
const float SHADOW_DEPTH_BIAS = 1.0;     // texels, on top of the receiver plane's slope
const float SHADOW_MIN_FILTER = 0.75;    // texels: the PCF radius of a point light
const float SHADOW_MAX_FILTER = 24.0;    // texels: the widest blocker search and PCF radius
const float SHADOW_MAX_SLOPE = 8.0;      // receiver depth per lateral texel, clamped
const float SHADOW_CASCADE_BLEND = 0.1;  // the outer part of a cascade blended into the next
const float SHADOW_PLANE_TOLERANCE = 2.0; // biases: how near a caster's plane passes the receiver
const float SHADOW_JOIN_TURN = 0.25;    // tolerances: a join's other wall's slope from the receiver's

// The casters' distances in the 2 x 2 texels from texel `base` (gather order: (0, 1), (1, 1),
// (1, 0), (0, 0)): the stored window depth made linear by the map's projection, and for a
// perspective map or cube face stretched from the distance along the map's axis to the
// distance along each texel's ray (what the maps stored when they held distances).
vec4 shadow_gather(ShadowMap m, bool cube, vec2 base) {
    float size = m.info.x;
    vec3 coord = vec3((base + 1.0) / size * m.up_scale.w, m.right_layer.w);
    vec4 z = cube ? textureGather(u_shadow_cubes, coord) : textureGather(u_shadow_maps, coord);
    if (m.info.z > 0.5) return m.linear.x + m.linear.y * z;
    vec4 along = m.linear.x / (z + m.linear.y);
    // the texel centres' ray slopes (tan) along the map's axes
    vec2 lo = ((base + 0.5) * (2.0 / size) - 1.0) * m.linear.z;
    vec2 hi = lo + (2.0 / size) * m.linear.z;
    vec4 x = vec4(lo.x, hi.x, hi.x, lo.x), y = vec4(hi.y, hi.y, lo.y, lo.y);
    return along * sqrt(1.0 + x * x + y * y);
}

// The receiver as the filters see it: its texel coordinate, its distance from the light and
// how near a caster's plane must pass to it to be taken for a surface through it.
struct ShadowReceiver {
    vec2 t;
    float dR;
    float tolerance;
    vec2 grad;  // the receiver's plane: depth per texel along the map's axes
    bool exact;  // an orthographic map, where a plane's depths are linear in the texels
};

// Where the 2 x 2 texels from `base` (gather order) are one plane, what it is to the receiver:
// 1 (lit) where, carried on to the receiver's texel, it meets the receiver's ray at the
// receiver or just beyond it (the receiver on its lit side): the other wall at a concave join,
// which the receiver's own plane runs on behind and so reads as a caster (a dark line along
// the join, 0.74 lit where nothing hides the light). -1 (hidden) where a plane turned from the
// receiver's passes in front of it there, by less than the bias: the other wall of a join that
// hides the light (a room's thin walls under a sun outside), which the bias let through along
// the join (a band up to 5 cm wide). 0 for anything else: a caster's edge (not a plane), the
// receiver's own surface, and a plane far from the receiver (the depth test decides).
float shadow_join(vec2 base, vec4 z, ShadowReceiver r) {
    if (abs(z.x + z.z - z.y - z.w) > r.tolerance) return 0.0;
    vec2 grad = 0.5 * vec2(z.y - z.x + z.z - z.w, z.x - z.w + z.y - z.z);
    float at = dot(z, vec4(0.25)) + dot(grad, r.t - (base + 1.0));
    float beyond = at - r.dR;
    // only where planes are exact: a perspective map's curve read a lit join as hidden
    bool turned = r.exact && length(grad - r.grad) > SHADOW_JOIN_TURN * r.tolerance;
    if (turned && beyond < 0.0 && beyond > -r.tolerance) return -1.0;
    return beyond >= -0.25 * r.tolerance && beyond <= r.tolerance ? 1.0 : 0.0;
}

// The 2 x 2 texels around texel coordinate t (gather order): each lit (1) where the caster is
// no nearer than `expected` (the receiver's plane there, minus the bias), all four as
// shadow_join says where they are a plane through the receiver or a join's other wall; their
// depths z and t's place between their centres f.
vec4 shadow_texels_lit(ShadowMap m, bool cube, vec2 t, float expected, ShadowReceiver r, out vec4 z, out vec2 f) {
    vec2 base = clamp(floor(t - 0.5), vec2(0.0), vec2(m.info.x - 2.0));
    z = shadow_gather(m, cube, base);
    float join = shadow_join(base, z, r);
    f = clamp(t - 0.5 - base, 0.0, 1.0);
    return join != 0.0 ? vec4(max(join, 0.0)) : vec4(greaterThanEqual(z, vec4(expected)));
}

// Lit fraction of 2 x 2 texels around texel coordinate t, bilinearly weighted
// (shadow_texels_lit).
float shadow_tap(ShadowMap m, bool cube, vec2 t, float expected, ShadowReceiver r) {
    vec4 z;
    vec2 f;
    vec4 lit = shadow_texels_lit(m, cube, t, expected, r, z, f);
    return mix(mix(lit.w, lit.z, f.x), mix(lit.x, lit.y, f.x), f.y);
}

// A filter region in texel coordinates around the point's texel: its centre's offset and two
// half axes (along the map's axes for a box or disc).
struct ShadowKernel {
    vec2 centre;
    vec2 x;
    vec2 y;
};

// Smooth filtering: taps on a lattice fixed in the map, whose weights slide as P moves (taps
// that moved with P, each a texel wide and several apart, made a penumbra rise in steps:
// bands, and rings for a disc). Along each of the kernel's axes the spacing is a power of two
// of texels, the two nearest the kernel's half width R (s0 <= R < 2 s0, and 2 s0), blended by
// where R lies between them; the coarser lattice is every other tap of the finer, so one set
// of taps serves both. A tap's weight on a lattice of spacing s is a box of half width
// sqrt(R^2 - s^2 / 4) with an edge one spacing wide: its variance is the box of half width R's
// at either spacing (docs/lights.md, "Shadows").
struct LatticeAxis {
    vec2 e;       // unit axis in texel space
    float s;      // the finer spacing s0, texels
    float c;      // the kernel's centre along e, in units of s
    vec2 half_w;  // the box's half width on each lattice (fine, coarse), in its own units
    float f;      // the coarse lattice's share
};

LatticeAxis lattice_axis(vec2 e, float R, vec2 centre) {
    LatticeAxis a;
    a.e = e;
    float level = log2(max(R, 1.0));
    a.s = exp2(floor(level));
    a.f = level - floor(level);
    a.c = dot(centre, e) / a.s;
    float r = R / a.s;  // 1 <= r < 2, or less below a texel
    a.half_w = vec2(sqrt(max(r * r - 0.25, 0.0)), sqrt(max(0.25 * r * r - 0.25, 0.0)));
    return a;
}

// The weights of fine tap q on the two lattices (0 on the coarse one at odd q).
vec2 lattice_weights(LatticeAxis a, float q) {
    float fine = clamp(a.half_w.x + 0.5 - abs(q - a.c), 0.0, 1.0);
    float coarse = mod(q, 2.0) < 0.5 ? clamp(a.half_w.y + 0.5 - abs(0.5 * (q - a.c)), 0.0, 1.0) : 0.0;
    return vec2(fine, coarse);
}

const int LATTICE_TAPS = 6;  // fine taps per axis: the coarse lattice's reach, |q - c| < 2.74

// How far from the centre (in fine spacings) a tap can weigh on a lattice whose share is not
// 0: the fine box's half width and half a tap, or the coarse one's (twice that) where the
// coarse lattice has a share. Taps beyond it add nothing that the result keeps, so the loops
// below stop there: a kernel of a texel or less (a point light's search) gathers 3 x 3 taps
// in 3 x 3 iterations instead of 36 (docs/lights.md, "Shadows").
float lattice_reach(LatticeAxis a) {
    float fine = a.half_w.x + 0.5;
    return a.f > 0.0 ? max(fine, 2.0 * (a.half_w.y + 0.5)) : fine;
}

// The kernel's lit fraction (or, with `blockers`, its blockers' depth: (sum, count, taps, sum of
// the squared differences from the receiver's depth)) from
// the lattice taps around t: each a 2 x 2 gather compared against the receiver's plane. A tap
// whose pairs of lattices all have a share of 0 (a kernel within one octave) is not gathered.
vec4 shadow_lattice(ShadowMap m, bool cube, ShadowKernel k, bool round_kernel, bool blockers,
                    float bias, ShadowReceiver receiver) {
    vec2 t = receiver.t;
    float size = m.info.x;
    vec2 len = vec2(length(k.x), length(k.y));
    vec2 e1 = len.x > 1e-6 ? k.x / len.x : vec2(1.0, 0.0);
    vec2 e2 = len.y > 1e-6 ? k.y / len.y : vec2(-e1.y, e1.x);
    vec2 C = t + k.centre;
    LatticeAxis a1 = lattice_axis(e1, len.x, C), a2 = lattice_axis(e2, len.y, C);
    // the taps within reach (a disc's weights are a1's along both axes): a subset of the
    // LATTICE_TAPS from floor(c - 2.74) + 1 that holds every tap with a weight that counts
    vec2 reach = vec2(lattice_reach(a1), lattice_reach(round_kernel ? a1 : a2));
    float first1 = floor(a1.c - reach.x) + 1.0, first2 = floor(a2.c - reach.y) + 1.0;
    int taps1 = min(int(ceil(a1.c + reach.x) - first1), LATTICE_TAPS);
    int taps2 = min(int(ceil(a2.c + reach.y) - first2), LATTICE_TAPS);
    // each pair's share: where it is 0 a tap's weight is counted without gathering
    vec4 share = vec4((1.0 - a1.f) * (1.0 - a2.f), (1.0 - a1.f) * a2.f, a1.f * (1.0 - a2.f), a1.f * a2.f);
    // sums for each pair of lattices (fine or coarse along each axis): x lit or blocker depth,
    // y weight (blocked weight for blockers), z all the weight
    vec4 ff = vec4(0.0), fc = vec4(0.0), cf = vec4(0.0), cc = vec4(0.0);
    for (int j = 0; j < taps2; ++j) {
        float q2 = first2 + float(j);
        vec2 w2 = lattice_weights(a2, q2);
        for (int i = 0; i < taps1; ++i) {
            float q1 = first1 + float(i);
            vec2 w1 = lattice_weights(a1, q1);
            if (round_kernel) {  // a disc: the radial distance on each lattice (same spacing)
                vec2 d = vec2(q1 - a1.c, q2 - a2.c);
                float fine = clamp(a1.half_w.x + 0.5 - length(d), 0.0, 1.0);
                bool even = mod(q1, 2.0) < 0.5 && mod(q2, 2.0) < 0.5;
                float coarse = even ? clamp(a1.half_w.y + 0.5 - 0.5 * length(d), 0.0, 1.0) : 0.0;
                w1 = vec2(fine, coarse);
                w2 = vec2(1.0);
            }
            vec4 w = vec4(w1.x * w2.x, w1.x * w2.y, w1.y * w2.x, w1.y * w2.y);
            if (all(lessThanEqual(w * share, vec4(0.0)))) {
                vec4 total = w * (blockers ? 4.0 : 1.0);
                ff.z += total.x;
                fc.z += total.y;
                cf.z += total.z;
                cc.z += total.w;
                continue;
            }
            vec2 X = q1 * a1.s * e1 + q2 * a2.s * e2;
            float expected = receiver.dR + dot(receiver.grad, X - t) - bias;
            vec4 v;
            if (blockers) {
                vec2 base = clamp(floor(X - 0.5), vec2(0.0), vec2(size - 2.0));
                vec4 z = shadow_gather(m, cube, base);
                // a join's other wall within the bias of P (shadow_join), looked for in the taps
                // about P's texel only (the kernel's taps look for it again)
                bool join = receiver.exact && dot(X - t, X - t) <= 2.0 && shadow_join(base, z, receiver) < 0.0;
                vec4 blocked = join ? vec4(1.0) : vec4(lessThan(z, vec4(expected)));
                vec4 g = z - receiver.dR;  // the spread about the receiver's depth: small numbers
                v = vec4(dot(blocked, z), dot(blocked, vec4(1.0)), 4.0, dot(blocked, g * g));
            } else {
                v = vec4(shadow_tap(m, cube, X, expected, receiver), 1.0, 1.0, 0.0);
            }
            ff += w.x * v;
            fc += w.y * v;
            cf += w.z * v;
            cc += w.w * v;
        }
    }
    if (round_kernel) {  // one level for both axes: the fine and the coarse disc
        vec4 n_ff = ff / max(ff.z, 1e-9), n_cc = cc / max(cc.z, 1e-9);
        return blockers ? mix(n_ff, n_cc, a1.f) : vec4(mix(n_ff.x, n_cc.x, a1.f));
    }
    if (blockers) {  // blocker sums, each lattice's normalised by its weight
        vec4 n_ff = ff / max(ff.z, 1e-9), n_fc = fc / max(fc.z, 1e-9), n_cf = cf / max(cf.z, 1e-9),
             n_cc = cc / max(cc.z, 1e-9);
        return mix(mix(n_ff, n_fc, a2.f), mix(n_cf, n_cc, a2.f), a1.f);
    }
    float l_ff = ff.x / max(ff.z, 1e-9), l_fc = fc.x / max(fc.z, 1e-9), l_cf = cf.x / max(cf.z, 1e-9),
          l_cc = cc.x / max(cc.z, 1e-9);
    return vec4(mix(mix(l_ff, l_fc, a2.f), mix(l_cf, l_cc, a2.f), a1.f));
}

// The part of a tube (a CylinderLight of half length `half_length` along unit a, centred at
// `origin`) that lights P, as (its centre along a, its half length): the mean and the spread
// (a box of the same variance) of the tube's points weighted by what each gives P, h / d^4 at
// perpendicular distance h (a line source seen by a receiver facing it), in closed form.
vec2 tube_segment(vec3 P, vec3 origin, vec3 a, float half_length, float radius) {
    vec3 rel = P - origin;
    float x = dot(rel, a);
    float h = max(length(rel - a * x), radius);
    float h2 = h * h;
    vec2 y = vec2(-half_length, half_length) - x;  // the tube's ends, from P's foot on the axis
    vec2 d2 = h2 + y * y;
    vec2 at = atan(y / h) / h;
    vec2 f0 = (y / d2 + at) / (2.0 * h2);
    vec2 f1 = -0.5 / d2;
    vec2 f2 = 0.5 * (at - y / d2);
    float w0 = max(f0.y - f0.x, 1e-30);
    float mean = (f1.y - f1.x) / w0;
    float variance = max((f2.y - f2.x) / w0 - mean * mean, 0.0);
    return vec2(x + mean, sqrt(3.0 * variance));
}

// The faces' axes (usdrender/gpu/shadow_plan.py CUBE_FACES: forward, up; right = forward x up)
const vec3 CUBE_FORWARD[6] = vec3[6](vec3(1, 0, 0), vec3(-1, 0, 0), vec3(0, 1, 0), vec3(0, -1, 0),
                                     vec3(0, 0, 1), vec3(0, 0, -1));
const vec3 CUBE_UP[6] = vec3[6](vec3(0, 1, 0), vec3(0, 1, 0), vec3(0, 0, -1), vec3(0, 0, 1),
                                vec3(0, 1, 0), vec3(0, 1, 0));

// Face `face` of the cube whose first face's record is `m`, built here rather than read: the
// faces share size, texel, scale and projection, so every pixel reads the same record (one
// load for all lanes) instead of the record of its own face (a load per lane); the matrix is
// the one shadow_plan.py makes, perspective(tan, near, far) @ look(origin, forward, right, up).
ShadowMap cube_face_map(ShadowMap m, int face, vec3 origin) {
    vec3 f = CUBE_FORWARD[face], up = CUBE_UP[face], right = cross(f, up);
    float s = 1.0 / m.linear.z;
    // reversed Z: clip z = (near / (far - near)) z_view + far near / (far - near)
    float a = m.linear.y, b = m.linear.x;
    vec4 r0 = s * vec4(right, -dot(right, origin));
    vec4 r1 = s * vec4(up, -dot(up, origin));
    vec4 r3 = vec4(f, -dot(f, origin));
    vec4 r2 = a * vec4(-f, dot(f, origin)) + vec4(0.0, 0.0, 0.0, b);
    m.view_projection = transpose(mat4(r0, r1, r2, r3));
    m.right_layer = vec4(right, m.right_layer.w + float(face));
    m.up_scale.xyz = up;
    return m;
}

int cube_face(vec3 d) {
    vec3 a = abs(d);
    if (a.x >= a.y && a.x >= a.z) return d.x >= 0.0 ? 0 : 1;
    if (a.y >= a.z) return d.y >= 0.0 ? 2 : 3;
    return d.z >= 0.0 ? 4 : 5;
}

#if TUBE_SHADOWS
const int TUBE_TAPS = 21;         // taps along a tube's line: W / s0 < 16 spacings, and margins
const int TUBE_EDGE_STEPS = 6;    // halvings of a run's end: to a texel from spacings up to 64
const float TUBE_THICKNESS = 0.5; // a caster's unseen depth behind its deepest front, per depth range

// (blocked fraction, the blocked texels' mean depth) of the 2 x 2 texels around X, bilinearly
// weighted, each compared against the receiver's plane there (as shadow_tap).
vec2 shadow_blocked_tap(ShadowMap m, bool cube, vec2 X, float expected, ShadowReceiver r) {
    vec4 z;
    vec2 f;
    vec4 lit = shadow_texels_lit(m, cube, X, expected, r, z, f);
    vec4 w = vec4((1.0 - f.x) * f.y, f.x * f.y, f.x * (1.0 - f.y), (1.0 - f.x) * (1.0 - f.y)) * (1.0 - lit);
    float b = dot(w, vec4(1.0));
    return vec2(b, b > 0.0 ? dot(w, z) / b : 0.0);
}

// The length of [a, b] (either order) inside [seg.x, seg.y].
float tube_cover(float a, float b, vec2 seg) {
    return max(min(max(a, b), seg.y) - max(min(a, b), seg.x), 0.0);
}

// A tube's line in the map (tube_back_projected): the row through P's texel, its direction and
// P's place along it, and how its taps are compared.
struct TubeLine {
    vec2 e;        // unit direction in texel space
    vec2 origin;   // the texel where x = 0 on the row
    vec2 t;        // P's texel
    float dR;      // P's distance
    vec2 grad;     // the receiver's plane
    float bias;
    int first;     // the cube's first face record, and its centre (cube_face_map)
    vec3 centre;
};

// (hidden fraction, depth) of the tap at x along the line. A tap off the face (the line runs
// as far as the tube's image, which may leave it) is read in the face its ray goes through
// (the depths are distances along each texel's ray in every face), without shadow_join (its
// planes are in the receiver's face); clamped to the face's edge it read the edge's casters
// (a step in a post's shadow where the receivers' face changed).
vec2 tube_tap(ShadowMap m, bool cube, TubeLine line, float x, ShadowReceiver receiver) {
    vec2 X = line.origin + x * line.e;
    float expected = line.dR + dot(line.grad, X - line.t) - line.bias;
    float size = m.info.x;
    if (cube && (any(lessThan(X, vec2(1.0))) || any(greaterThan(X, vec2(size - 1.0))))) {
        vec3 right = m.right_layer.xyz, up = m.up_scale.xyz;
        vec2 ndc = (X / size * 2.0 - 1.0) * m.linear.z;
        vec3 d = cross(up, right) + ndc.x * right + ndc.y * up;
        ShadowMap n = cube_face_map(shadow_maps[line.first], cube_face(d), line.centre);
        vec3 forward = cross(n.up_scale.xyz, n.right_layer.xyz);
        vec2 there = vec2(dot(d, n.right_layer.xyz), dot(d, n.up_scale.xyz)) / (dot(d, forward) * m.linear.z);
        ShadowReceiver elsewhere = receiver;
        elsewhere.tolerance = -1.0;  // no plane is taken for the receiver's (shadow_join)
        return shadow_blocked_tap(n, cube, (there * 0.5 + 0.5) * size, expected, elsewhere);
    }
    return shadow_blocked_tap(m, cube, X, expected, receiver);
}

// The edge between hidden tap x_hidden and lit tap x_lit, halved down to a texel: (x, depth
// of the hidden side). A run's ends at its taps would move in steps of the spacing from one
// row to the next (bands in the penumbra).
vec2 tube_edge(ShadowMap m, bool cube, TubeLine line, float x_hidden, float x_lit, float z,
               ShadowReceiver receiver) {
    for (int i = 0; i < TUBE_EDGE_STEPS && abs(x_lit - x_hidden) > 1.0; ++i) {
        float x = 0.5 * (x_hidden + x_lit);
        vec2 tap = tube_tap(m, cube, line, x, receiver);
        if (tap.x >= 0.5) {
            x_hidden = x;
            z = tap.y;
        } else {
            x_lit = x;
        }
    }
    return vec2(0.5 * (x_hidden + x_lit), z);
}

// The part of the tube (seg, at k = 1) that a run of hidden taps from ends.x to ends.y (their
// front depths `front`, the run's depths from `range.x` to `range.y`) hides from P, the caster
// taken as solid from its front down to the run's deepest depth and half as far again (a
// round caster's back, unseen from the light's centre): an end facing away from P's texel
// hides the tube through that depth, an end facing it through its front.
float tube_run_hidden(vec2 ends, vec2 front, vec2 range, float dR, float depth_scale, vec2 seg) {
    float back = min(range.y + TUBE_THICKNESS * (range.y - range.x), dR);
    vec2 z = vec2(ends.x < 0.0 ? back : front.x, ends.y > 0.0 ? back : front.y);
    vec2 k = max((dR - z) / (depth_scale > 0.0 ? vec2(depth_scale) : max(z, vec2(1e-6))), vec2(1e-4));
    return tube_cover(ends.x / k.x, ends.y / k.y, seg);
}

// (lit fraction, caster-to-receiver distance) of P under a tube, by back-projection: a caster
// at offset x along the tube's line in the map (texels at P's depth) and depth z hides the
// tube's point at x / k, k = (dR - z) / z (similar triangles). Taps along the line, on a
// lattice fixed in the map (spacing s0, a power of two, W / 16 < s0 <= W / 8 for the line's
// length W), make runs of hidden taps, their ends found to a texel (tube_edge), each a caster
// solid behind its front (tube_run_hidden); the tube is a box along its axis, `light` (its
// centre, half length) in texels at k = 1 (tube_segment). Across the line, the two rows
// about P, by distance. A PCSS kernel of the casters' mean depth hid a ball's cap-shaped
// front as if all of it were as near the tube as its top: a light core where the tube is
// hidden.
vec2 tube_back_projected(ShadowMap m, bool cube, vec2 t, vec2 e, vec2 light, float depth_scale,
                         float dR, vec2 grad, float bias, ShadowReceiver receiver, int first_face, vec3 centre) {
    float half_length = max(light.y, 0.25);
    vec2 seg = vec2(light.x - half_length, light.x + half_length);
    // casters up to halfway (k <= 1) can hide the tube from P: the line from P's texel on
    float lo = min(0.0, seg.x), hi = max(0.0, seg.y);
    float s0 = exp2(floor(log2(max((hi - lo) / 8.0, 1.0))));
    vec2 across = vec2(-e.y, e.x);
    float te = dot(t, e), ta = dot(t, across);
    float first = floor((te + lo) / s0) - 1.0;
    int taps = min(int(ceil((te + hi) / s0 - first)) + 2, TUBE_TAPS);
    float row0 = floor(ta), fa = ta - row0;
    float hidden = 0.0;
    vec2 depth = vec2(0.0);  // the hidden taps' depth sum and weight (the gap)
    for (int r = 0; r < 2; ++r) {
        float row_weight = r == 0 ? 1.0 - fa : fa;
        if (row_weight <= 0.0) continue;
        TubeLine line = TubeLine(e, (row0 + float(r)) * across + te * e, t, dR, grad, bias, first_face, centre);
        float sum = 0.0;
        bool open = false;
        vec2 ends = vec2(0.0), front = vec2(0.0), range = vec2(0.0);
        vec2 previous = vec2(0.0);  // the last tap: x, depth
        for (int i = 0; i < taps; ++i) {
            float x = (first + float(i)) * s0 - te;  // along the line from P's texel
            vec2 tap = tube_tap(m, cube, line, x, receiver);
            bool hides = tap.x >= 0.5;
            if (hides && !open) {
                vec2 edge = i > 0 ? tube_edge(m, cube, line, x, previous.x, tap.y, receiver)
                                  : vec2(x - 0.5 * s0, tap.y);
                open = true;
                ends.x = edge.x;
                front.x = edge.y;
                range = vec2(min(tap.y, edge.y), max(tap.y, edge.y));
            } else if (!hides && open) {
                vec2 edge = tube_edge(m, cube, line, previous.x, x, previous.y, receiver);
                range = vec2(min(range.x, edge.y), max(range.y, edge.y));
                sum += tube_run_hidden(vec2(ends.x, edge.x), vec2(front.x, edge.y), range, dR, depth_scale, seg);
                open = false;
            }
            if (hides) {
                range = vec2(min(range.x, tap.y), max(range.y, tap.y));
                depth += row_weight * vec2(tap.y, 1.0);
            }
            previous = vec2(x, tap.y);
        }
        if (open) {
            sum += tube_run_hidden(vec2(ends.x, previous.x + 0.5 * s0), vec2(front.x, previous.y), range, dR,
                                   depth_scale, seg);
        }
        hidden += row_weight * sum;
    }
    if (depth.y <= 0.0) return vec2(1.0, 0.0);
    float lit = clamp(1.0 - hidden / (2.0 * half_length), 0.0, 1.0);
    return vec2(lit, max(dR - depth.x / depth.y, 0.0));
}

#endif

// (lit fraction, caster-to-receiver distance) of P in one map.
vec2 shadow_in_map(ShadowLight s, ShadowMap m, bool cube, vec3 P, vec3 N, vec3 origin, vec3 dir) {
    bool ortho = m.info.z > 0.5;
    vec3 w = ortho ? dir : normalize(P - origin);  // the light's ray at P
    // a texel's world size at P: perspective texels grow with the depth along the map's axis
    // (forward = up x right), so a plane facing the light gets the same kernel everywhere
    float texel = ortho ? m.info.y
                        : m.info.y * max(dot(P - origin, cross(m.up_scale.xyz, m.right_layer.xyz)), 1e-6);
    float n_w = dot(N, w);
    float sin_t = sqrt(clamp(1.0 - n_w * n_w, 0.0, 1.0));
    vec3 Q = P + N * (SHADOW_NORMAL_OFFSET * texel * sin_t * (n_w <= 0.0 ? 1.0 : -1.0));
    vec4 clip = m.view_projection * vec4(Q, 1.0);
    if (clip.w <= 0.0) return vec2(1.0, 0.0);
    vec2 ndc = clip.xy / clip.w;
    if (any(greaterThan(abs(ndc), vec2(1.0)))) return vec2(1.0, 0.0);
    float size = m.info.x;
    vec2 t = (ndc * 0.5 + 0.5) * size;
    float dR = ortho ? dot(Q, dir) : length(Q - origin);
    // the receiver's plane: depth change per texel along the map's axes (receiver-plane bias)
    vec3 u = m.right_layer.xyz, v = m.up_scale.xyz;
    if (!ortho) {
        u = normalize(u - w * dot(u, w));
        v = normalize(cross(w, u)) * sign(dot(cross(w, u), v));
    }
    float facing = min(n_w, -0.1);  // light arrives against the normal (n.w < 0)
    vec2 grad = clamp(-vec2(dot(N, u), dot(N, v)) / facing, -SHADOW_MAX_SLOPE, SHADOW_MAX_SLOPE) * texel;
    float bias = SHADOW_DEPTH_BIAS * texel + 0.5 * (abs(grad.x) + abs(grad.y));
    ShadowReceiver receiver = ShadowReceiver(t, dR, SHADOW_PLANE_TOLERANCE * bias, grad, ortho);
#if TUBE_SHADOWS
    if (s.maps.w > 1.5) {
        // a CylinderLight: the part of its length that lights P, seen along its axis in the map
        // (docs/lights.md, "Shadows"), back-projected from the casters along that line
        vec3 a = normalize(lights[int(s.falloff.w)].axis_u_extent.xyz);
        vec2 seg = tube_segment(P, origin, a, s.size.x, s.size.y);
        vec2 along = vec2(dot(a, u), dot(a, v));  // foreshortened: |along| = sin(a, w)
        // the line's direction at P's texel: the image of the plane through the light's centre,
        // P and the axis, which holds every ray from P to the tube (the map's image of w + delta
        // a about P's ray w). In the faces the axis points into it runs from P's texel to the
        // face's centre, where the axis has no component along the map's own axes
        vec3 right = m.right_layer.xyz, up = m.up_scale.xyz, forward = cross(up, right);
        float wf = ortho ? 1.0 : dot(w, forward), af = ortho ? 0.0 : dot(a, forward);
        vec2 image = vec2(dot(a, right) * wf - dot(w, right) * af, dot(a, up) * wf - dot(w, up) * af);
        vec2 e = length(image) > 1e-6 ? normalize(image) : vec2(1.0, 0.0);
        vec2 light = vec2(dot(along, e) * seg.x, length(along) * seg.y) / texel;
        float depth_scale = ortho ? m.info.w : 0.0;
        return tube_back_projected(m, cube, t, e, light, depth_scale, dR, grad, bias, receiver, int(s.maps.x),
                                   origin);
    }
#endif
    // blocker search: as far as the light's size lets a caster reach (the kernel with a
    // blocker halfway: its gap over its distance 1)
    vec2 light_texels = ortho ? s.size.xy * m.info.w / texel : s.size.xy / texel;
    ShadowKernel search = ShadowKernel(vec2(0.0), vec2(clamp(light_texels.x, 1.0, SHADOW_MAX_FILTER), 0.0),
                                       vec2(0.0, clamp(light_texels.y, 1.0, SHADOW_MAX_FILTER)));
    // only the kernel drops a surface through the receiver: the search keeps it in the
    // blockers' depth, so a penumbra keeps its width (dropping it there too darkened a band
    // of a softbox's floor)
    vec4 found = shadow_lattice(m, cube, search, false, true, bias, receiver);
    if (found.y <= 0.0) return vec2(1.0, 0.0);
    // the blockers' depth: the far end of a uniform spread of their mean and variance (mean +
    // sqrt(3) sigma), not their mean. A sphere's blockers run from its cap to its silhouette,
    // and the penumbra's outer edge is the silhouette's: from the mean the penumbra came out too
    // wide (docs/lights.md, "Filtering (PCSS)"); one flat blocker has no spread and is as before
    float dB = found.x / found.y;
    float mean_gap = dB - dR;
    float spread = sqrt(max(found.w / found.y - mean_gap * mean_gap, 0.0));
    dB = min(dB + 1.7320508 * spread, dR);
    // every texel of the search blocked, and the kernel within it: the umbra
    bool umbra = found.y >= found.z * 0.9999;
    float gap = max(dR - dB, 0.0);
    // the penumbra: similar triangles from the light's size through the blockers' depth
    float k = ortho ? gap / m.info.w : gap / max(dB, 1e-6);
    vec2 radius = clamp(light_texels * k, vec2(SHADOW_MIN_FILTER), vec2(SHADOW_MAX_FILTER));
    ShadowKernel kernel = ShadowKernel(vec2(0.0), vec2(radius.x, 0.0), vec2(0.0, radius.y));
    if (umbra && all(lessThanEqual(radius, vec2(search.x.x, search.y.y)))) return vec2(0.0, gap);
    bool round_light = s.maps.w > 0.5;
    return vec2(shadow_lattice(m, cube, kernel, round_light, false, bias, receiver).x, gap);
}

// (lit fraction, caster distance) of P for a shadowed light: its cascade (blended into the
// next near a cascade's edge), its perspective map or its cube face.
vec2 shadow_visibility(ShadowLight s, vec3 P, vec3 N, vec3 origin, vec3 dir) {
    int first = int(s.maps.x), count = int(s.maps.y), kind = int(s.maps.z);
    if (kind == 2) {
        int face = cube_face(P - origin);
        return shadow_in_map(s, cube_face_map(shadow_maps[first], face, origin), true, P, N, origin, dir);
    }
    if (kind == 1) return shadow_in_map(s, shadow_maps[first], false, P, N, origin, dir);
    for (int i = 0; i < count; ++i) {
        ShadowMap m = shadow_maps[first + i];
        vec4 clip = m.view_projection * vec4(P, 1.0);
        float edge = max(abs(clip.x), abs(clip.y));
        float limit = max(1.0 - (SHADOW_MAX_FILTER + 2.0) * 2.0 / m.info.x, 0.5);
        if (edge > limit) continue;
        vec2 here = shadow_in_map(s, m, false, P, N, origin, dir);
        float blend = (edge - (limit - SHADOW_CASCADE_BLEND)) / SHADOW_CASCADE_BLEND;
        if (blend > 0.0 && i + 1 < count) {
            vec2 next = shadow_in_map(s, shadow_maps[first + i + 1], false, P, N, origin, dir);
            return mix(here, next, clamp(blend, 0.0, 1.0));
        }
        return here;
    }
    return vec2(1.0, 0.0);
}

// The lit fraction of P for ShadowLight `record`, with shadow:distance and shadow:falloff
// fading the shadow with the distance from its caster to P (UsdLux ShadowAPI).
float shadow_lit(int record, vec3 P, vec3 N, vec3 origin, vec3 dir) {
    ShadowLight s = shadow_lights[record];
    vec2 vis = shadow_visibility(s, P, N, origin, dir);
    float strength = 1.0;
    float max_distance = s.falloff.x, zone = s.falloff.y;
    if (max_distance > 0.0) {
        if (zone > 0.0) {
            float fade = clamp((max_distance - vis.y) / min(zone, max_distance), 0.0, 1.0);
            strength = pow(fade, s.falloff.z);
        } else {
            strength = vis.y <= max_distance ? 1.0 : 0.0;
        }
    }
    return 1.0 - (1.0 - vis.x) * strength;
}

// What multiplies a shadowed light's contribution at P: shadow:color where it is hidden,
// white where lit.
vec3 light_shadow(int index, vec3 P, vec3 N, vec3 origin, vec3 dir) {
    int record = int(light_details[index].weights.w);
    return mix(shadow_lights[record].color.rgb, vec3(1.0), shadow_lit(record, P, N, origin, dir));
}
