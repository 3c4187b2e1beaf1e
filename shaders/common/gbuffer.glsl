// G-buffer layout, 20 bytes/pixel; position is rebuilt from depth.
//   depth        D32F, reversed Z
//   normal_mat   RGBA16UI, 64 bits: octahedral normal 2 x 18 bits | metallic 12 | material 16
//   albedo_rough RGBA16 unorm: diffuseColor.rgb, roughness
// 18-bit octahedral normals keep about 4e-6 rad: highlights down to roughness 0.1 do not move
// (16-bit ones visibly shift highlights below roughness 0.4). numpy twins: passes/gbuffer.py.
const float OCT_SCALE = 262143.0;      // 2^18 - 1
const float METALLIC_SCALE = 4095.0;   // 2^12 - 1

vec2 oct_wrap(vec2 v) {
    return (1.0 - abs(v.yx)) * vec2(v.x >= 0.0 ? 1.0 : -1.0, v.y >= 0.0 ? 1.0 : -1.0);
}

vec2 encode_normal(vec3 n) {
    n /= abs(n.x) + abs(n.y) + abs(n.z);
    vec2 e = n.z >= 0.0 ? n.xy : oct_wrap(n.xy);
    return e * 0.5 + 0.5;
}

// The octahedral direction before normalization: 1/sqrt(3) <= length <= 1, and the same
// sign of dot product with any vector as the normal (light culling needs no more).
vec3 decode_direction(vec2 e) {
    e = e * 2.0 - 1.0;
    vec3 n = vec3(e, 1.0 - abs(e.x) - abs(e.y));
    float t = clamp(-n.z, 0.0, 1.0);
    n.x += n.x >= 0.0 ? -t : t;
    n.y += n.y >= 0.0 ? -t : t;
    return n;
}

vec3 decode_normal(vec2 e) {
    return normalize(decode_direction(e));
}

uvec4 pack_normal_material(vec3 n, float metallic, uint material) {
    vec2 e = encode_normal(n);
    uint ux = uint(round(e.x * OCT_SCALE));
    uint uy = uint(round(e.y * OCT_SCALE));
    uint m = uint(round(clamp(metallic, 0.0, 1.0) * METALLIC_SCALE));
    uint lo = ux | (uy << 18);
    uint hi = (uy >> 14) | (m << 4) | (material << 16);
    return uvec4(lo & 0xFFFFu, lo >> 16, hi & 0xFFFFu, hi >> 16);
}

vec2 unpack_octahedral(uvec4 p) {
    uint lo = p.x | (p.y << 16);
    uint hi = p.z | (p.w << 16);
    return vec2(lo & 0x3FFFFu, (lo >> 18) | ((hi & 0xFu) << 14)) / OCT_SCALE;
}

void unpack_normal_material(uvec4 p, out vec3 n, out float metallic, out uint material) {
    uint hi = p.z | (p.w << 16);
    n = decode_normal(unpack_octahedral(p));
    metallic = float((hi >> 4) & 0xFFFu) / METALLIC_SCALE;
    material = hi >> 16;
}
