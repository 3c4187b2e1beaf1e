// What the lighting needs at one shading point, whether it came from the G-buffer or a
// forward-rasterized fragment: both paths build it with surface_from_material, which
// evaluates the material's constants and the textured inputs (see gpu/material_textures.py).
#include "common/scene.glsl"
struct Surface {
    vec3 position;
    vec3 normal;
    vec3 albedo;
    float metallic;
    float roughness;
    float opacity;
    vec3 emissive;   // radiance, already scaled by the camera's exposure
    float occlusion;
    vec3 specular;   // specularColor (specular workflow)
    float ior;
    float clearcoat;
    float clearcoat_roughness;
    uint material;
};

// Textured inputs, in the order of usdrender.scene.materials.TEXTURED_INPUTS.
const int TEX_DIFFUSE = 0;
const int TEX_METALLIC = 1;
const int TEX_ROUGHNESS = 2;
const int TEX_NORMAL = 3;
const int TEX_OPACITY = 4;
const int TEX_EMISSIVE = 5;
const int TEX_OCCLUSION = 6;
const int TEX_SPECULAR = 7;
const int TEX_IOR = 8;
const int TEX_CLEARCOAT = 9;
const int TEX_CLEARCOAT_ROUGHNESS = 10;
const int TEX_COUNT = 11;
const int WRAP_BLACK = 0;
const int WRAP_MIRROR = 3;

uniform sampler2D u_tex[TEX_COUNT];
uniform int u_tex_channel[TEX_COUNT];  // -1: untextured; 0-3: r, g, b, a; 4: rgb
uniform vec4 u_tex_scale[TEX_COUNT];
uniform vec4 u_tex_bias[TEX_COUNT];
uniform vec3 u_tex_row0[TEX_COUNT];    // UsdTransform2d as a 2x3 matrix
uniform vec3 u_tex_row1[TEX_COUNT];
uniform ivec2 u_tex_wrap[TEX_COUNT];   // black, clamp, repeat, mirror; repeat/clamp by sampler
// UDIM sets: a texture array per input and the layer of each tile 1001-1100 (-1: no tile)
uniform sampler2DArray u_tex_udim[TEX_COUNT];
uniform int u_tex_is_udim[TEX_COUNT];
uniform int u_udim_layer[TEX_COUNT * 100];

// A material program variant (usdrender/gpu/material_variants.py) knows at compile time which
// inputs its materials texture and which of those are UDIM sets: the untaken texture branches and
// their samplers are compiled out. Without MATERIAL_VARIANT (a plugin's material_program) both
// are read per draw from the uniforms.
#ifdef MATERIAL_VARIANT
bool textured(int i) { return ((MATERIAL_TEXTURED >> i) & 1) != 0; }
bool udim_input(int i) { return ((MATERIAL_UDIM >> i) & 1) != 0; }
#else
bool textured(int i) { return u_tex_channel[i] >= 0; }
bool udim_input(int i) { return u_tex_is_udim[i] != 0; }
#endif

// UsdPrimvarReader inputs: the vertex primvar (rgb: a float3 reader's primvar, a: a float
// reader's) feeds the inputs whose bits are set in the material's primvar.xy, in the order of
// usdrender.scene.materials.RGB_PRIMVAR_INPUTS and A_PRIMVAR_INPUTS.
const uint PV_DIFFUSE = 1u;
const uint PV_EMISSIVE = 2u;
const uint PV_SPECULAR = 4u;
const uint PV_OPACITY = 1u;
const uint PV_ROUGHNESS = 2u;
const uint PV_METALLIC = 4u;
const uint PV_CLEARCOAT = 8u;
const uint PV_CLEARCOAT_ROUGHNESS = 16u;
const uint PV_IOR = 32u;
const uint PV_OCCLUSION = 64u;
// Object.info.z: which channels of the vertex primvar hold what the object's material reads
const uint PRIMVAR_RGB = 1u;
const uint PRIMVAR_A = 2u;

float mirror_wrap(float x) { return 1.0 - abs(mod(x, 2.0) - 1.0); }

// UsdUVTexture: texel * scale + bias, after the wrap modes; 'black' outside [0, 1] is 0.
vec4 texture_input(int i, vec2 st) {
    vec2 uv = vec2(dot(u_tex_row0[i], vec3(st, 1.0)), dot(u_tex_row1[i], vec3(st, 1.0)));
    if (udim_input(i)) {
        ivec2 cell = ivec2(floor(uv));
        int tile = cell.x + 10 * cell.y;  // tile 1001 + u + 10 v
        int layer = (cell.x >= 0 && cell.x < 10 && tile >= 0 && tile < 100) ?
                    u_udim_layer[i * 100 + tile] : -1;
        if (layer < 0) return u_tex_bias[i];
        // gradients of the unwrapped uv keep mip selection continuous across tile edges
        return textureGrad(u_tex_udim[i], vec3(fract(uv), float(layer)), dFdx(uv), dFdy(uv)) *
               u_tex_scale[i] + u_tex_bias[i];
    }
    ivec2 wrap = u_tex_wrap[i];
    if ((wrap.x == WRAP_BLACK && (uv.x < 0.0 || uv.x > 1.0)) ||
        (wrap.y == WRAP_BLACK && (uv.y < 0.0 || uv.y > 1.0))) {
        return u_tex_bias[i];
    }
    if (wrap.x == WRAP_MIRROR) uv.x = mirror_wrap(uv.x);
    if (wrap.y == WRAP_MIRROR) uv.y = mirror_wrap(uv.y);
    return texture(u_tex[i], uv) * u_tex_scale[i] + u_tex_bias[i];
}

float texture_scalar(int i, vec2 st) {
    vec4 v = texture_input(i, st);
    int c = u_tex_channel[i];
    return c == 4 ? v.r : v[c];
}

// An input: its texture, else the vertex primvar if a reader feeds it (its bit in ``fed``),
// else its constant.
vec3 input3(int tex, uint fed, uint bit, vec3 primvar, vec3 constant, vec2 st) {
    if (textured(tex)) return texture_input(tex, st).rgb;
    return (fed & bit) != 0u ? primvar : constant;
}

float input1(int tex, uint fed, uint bit, float primvar, float constant, vec2 st) {
    if (textured(tex)) return texture_scalar(tex, st);
    return (fed & bit) != 0u ? primvar : constant;
}

// Tangent-space normal maps with the frame taken from screen-space derivatives of position
// and st, as Storm's previewSurface does ("Surface Gradient-Based Bump Mapping", 2020).
vec3 perturb_normal(vec3 P, vec3 N, vec2 st, vec3 tangent_normal) {
    vec3 dPdx = dFdx(P);
    vec3 dPdy = dFdy(P);
    vec3 sigma_x = dPdx - dot(dPdx, N) * N;
    vec3 sigma_y = dPdy - dot(dPdy, N) * N;
    float flip = dot(dPdy, cross(N, dPdx)) < 0.0 ? -1.0 : 1.0;
    vec2 dSTdx = dFdx(st);
    vec2 dSTdy = dFdy(st);
    float det = dot(dSTdx, vec2(dSTdy.y, -dSTdy.x));
    float sign_det = det < 0.0 ? -1.0 : 1.0;
    vec2 inv_c0 = sign_det * vec2(dSTdy.y, -dSTdx.y);
    vec3 T = sigma_x * inv_c0.x + sigma_y * inv_c0.y;
    if (abs(det) > 0.0) T = normalize(T);
    vec3 B = (sign_det * flip) * cross(N, T);
    return normalize(mat3(T, B, N) * normalize(tangent_normal));
}

// MaterialX graphs: a material's constants reach its generated GLSL as parameters, set with its
// textures before its draws (usdrender/gpu/material_textures.py); Material.extra.z is its graph + 1.
// evaluate_graph is defined in common/material_graphs.glsl, included at the end of this file.
uniform vec4 u_graph_param[64];
void evaluate_graph(int graph, vec2 st, vec3 P, vec3 N, vec4 primvar, uint primvar_valid,
                    float exposure, inout Surface s);

// Each input: its texture, else the vertex primvar where a reader feeds it, else its constant
// (for a reader-fed input that is the reader's fallback, used where the primvar is missing).
// ``primvar_valid``: the object's PRIMVAR_RGB | PRIMVAR_A.
Surface surface_from_material(uint material, vec4 primvar, uint primvar_valid, vec2 st,
                              vec3 position, vec3 normal) {
    Material m = materials[material];
    uint rgb = (primvar_valid & PRIMVAR_RGB) != 0u ? uint(m.primvar.x) : 0u;
    uint a = (primvar_valid & PRIMVAR_A) != 0u ? uint(m.primvar.y) : 0u;
    float pv = primvar.a;
    Surface s;
    s.position = position;
    s.normal = normal;
    s.albedo = clamp(input3(TEX_DIFFUSE, rgb, PV_DIFFUSE, primvar.rgb, m.diffuse_opacity.rgb, st),
                     0.0, 1.0);
    s.metallic = clamp(input1(TEX_METALLIC, a, PV_METALLIC, pv, m.params.x, st), 0.0, 1.0);
    s.roughness = clamp(input1(TEX_ROUGHNESS, a, PV_ROUGHNESS, pv, m.params.y, st), 0.0, 1.0);
    s.opacity = input1(TEX_OPACITY, a, PV_OPACITY, pv, m.diffuse_opacity.a, st);
    // the constant is stored exposed; the primvar is scaled here like it
    s.emissive = input3(TEX_EMISSIVE, rgb, PV_EMISSIVE, primvar.rgb * m.primvar.z, m.emissive_ior.rgb,
                        st);
    s.occlusion = input1(TEX_OCCLUSION, a, PV_OCCLUSION, pv, m.extra.x, st);
    s.specular = input3(TEX_SPECULAR, rgb, PV_SPECULAR, primvar.rgb, m.specular_workflow.rgb, st);
    s.ior = input1(TEX_IOR, a, PV_IOR, pv, m.emissive_ior.w, st);
    s.clearcoat = input1(TEX_CLEARCOAT, a, PV_CLEARCOAT, pv, m.params.z, st);
    s.clearcoat_roughness = input1(TEX_CLEARCOAT_ROUGHNESS, a, PV_CLEARCOAT_ROUGHNESS, pv, m.params.w,
                                   st);
    if (textured(TEX_NORMAL)) {
        s.normal = perturb_normal(position, normal, st, texture_input(TEX_NORMAL, st).xyz);
    }
#ifdef MATERIAL_VARIANT
    int graph = MATERIAL_GRAPH;  // the variant's one graph case, -1: none
#else
    int graph = int(m.extra.z) - 1;
#endif
    if (graph >= 0) {
        evaluate_graph(graph, st, position, normal, primvar, primvar_valid, m.primvar.z, s);
    }
    s.material = material;
    return s;
}

// UsdPreviewSurface opacityThreshold: fragments below it are cut out (masked materials).
bool cut_out(Surface s) {
    float threshold = materials[s.material].extra.y;
    return threshold > 0.0 && s.opacity < threshold;
}

// after everything it may call (the generated graphs use texture_input and perturb_normal)
#include "common/material_graphs.glsl"
