#version 430
// Exposure in stops, then the tone curve; alpha passes through. numpy twins in
// tests/reference.py (tonemap_reference).
uniform sampler2D u_source;  // the HDR image
uniform float u_exposure_scale;
uniform float u_white_point;
uniform int u_operator;  // see OPERATORS in usdrender/passes/tonemap.py

out vec4 out_color;

vec3 reinhard(vec3 x) { return x / (x + 1.0); }

// Reinhard et al. 2002, eq. 4: the white point maps to 1.
vec3 reinhard_extended(vec3 x, float w) { return x * (1.0 + x / (w * w)) / (1.0 + x); }

// Narkowicz 2016, "ACES Filmic Tone Mapping Curve".
vec3 aces_fitted(vec3 x) {
    return clamp((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0);
}

// KhronosGroup/ToneMapping, PBR Neutral (2024).
vec3 khronos_pbr_neutral(vec3 color) {
    const float start_compression = 0.8 - 0.04;
    const float desaturation = 0.15;
    float x = min(color.r, min(color.g, color.b));
    float offset = x < 0.08 ? x - 6.25 * x * x : 0.04;
    color -= offset;
    float peak = max(color.r, max(color.g, color.b));
    if (peak < start_compression) return color;
    const float d = 1.0 - start_compression;
    float new_peak = 1.0 - d * d / (peak + d - start_compression);
    color *= new_peak / peak;
    float g = 1.0 - 1.0 / (desaturation * (peak - new_peak) + 1.0);
    return mix(color, vec3(new_peak), g);
}

// AgX (Sobotka; Blender 4's default view), the minimal fit by Wrensch 2023: inset matrix,
// log2 encoding over [-12.47, 4.03] EV, 6th-order contrast polynomial, outset matrix, then
// the 2.2 display EOTF so the result is display-linear like the other operators.
vec3 agx(vec3 v) {
    const mat3 inset = mat3(0.842479062253094, 0.0423282422610123, 0.0423756549057051,
                            0.0784335999999992, 0.878468636469772, 0.0784336,
                            0.0792237451477643, 0.0791661274605434, 0.879142973793104);
    const mat3 outset = mat3(1.19687900512017, -0.0528968517574562, -0.0529716355144438,
                             -0.0980208811401368, 1.15190312990417, -0.0980434501171241,
                             -0.0990297440797205, -0.0989611768448433, 1.15107367264116);
    const float min_ev = -12.47393;
    const float max_ev = 4.026069;
    v = inset * v;
    v = clamp(log2(max(v, vec3(1e-10))), min_ev, max_ev);
    v = (v - min_ev) / (max_ev - min_ev);
    vec3 x2 = v * v;
    vec3 x4 = x2 * x2;
    v = 15.5 * x4 * x2 - 40.14 * x4 * v + 31.96 * x4 - 6.868 * x2 * v + 0.4298 * x2
        + 0.1191 * v - 0.00232;
    v = outset * v;
    return pow(max(v, vec3(0.0)), vec3(2.2));
}

void main() {
    vec4 hdr = texelFetch(u_source, ivec2(gl_FragCoord.xy), 0);
    vec3 c = max(hdr.rgb, vec3(0.0)) * u_exposure_scale;
    if (u_operator == 1) c = reinhard(c);
    else if (u_operator == 2) c = reinhard_extended(c, u_white_point);
    else if (u_operator == 3) c = aces_fitted(c);
    else if (u_operator == 4) c = khronos_pbr_neutral(c);
    else if (u_operator == 5) c = agx(c);
    out_color = vec4(c, hdr.a);
}
