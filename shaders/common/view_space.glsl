// View-space positions and normals from the G-buffer, for the screen-space passes.
// View space is USD's camera space: x right, y up, looking down -z.
#include "common/gbuffer.glsl"
#include "common/gbuffer_textures.glsl"
#include "common/camera.glsl"

bool covered(ivec2 px) { return texelFetch(u_depth, px, 0).r > 0.0; }  // reversed Z, cleared to 0

#include "common/view_z.glsl"

vec3 view_position_at(vec2 frag, float depth) {
    mat4 p = u_projection;
    vec2 ndc = frag / u_size * 2.0 - 1.0;
    float z = view_z(depth);
    float w = p[2][3] * z + p[3][3];
    return vec3((ndc.x * w - p[2][0] * z - p[3][0]) / p[0][0],
                (ndc.y * w - p[2][1] * z - p[3][1]) / p[1][1], z);
}

vec3 view_position(ivec2 px) {
    return view_position_at(vec2(px) + 0.5, texelFetch(u_depth, px, 0).r);
}

vec3 view_normal(ivec2 px, out float metallic, out uint material) {
    vec3 n;
    unpack_normal_material(texelFetch(u_normal_material, px, 0), n, metallic, material);
    return normalize(mat3(u_view) * n);
}

// Window coordinates (pixels, GL's bottom-left origin) of a view-space point.
vec3 project_to_window(vec3 p) {
    vec4 c = u_projection * vec4(p, 1.0);
    return vec3((c.xy / c.w * 0.5 + 0.5) * u_size, c.z / c.w);
}
