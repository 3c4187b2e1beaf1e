// Reads one G-buffer pixel back into a Surface (position rebuilt from reversed-Z depth).
// Shared by every deferred lighting mode.
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/gbuffer.glsl"
#include "common/gbuffer_textures.glsl"
#include "common/gbuffer_inputs.glsl"
uniform sampler2D u_albedo_roughness;
uniform mat4 u_inverse_view_projection;

// The world position at pixel px of reversed-Z window depth ``depth``.
vec3 pixel_position(ivec2 px, float depth) {
    vec3 ndc = vec3((vec2(px) + 0.5) / u_size * 2.0 - 1.0, depth);
    vec4 world = u_inverse_view_projection * vec4(ndc, 1.0);
    return world.xyz / world.w;
}

bool gbuffer_surface(ivec2 px, out Surface s) {
    float depth = texelFetch(u_depth, px, 0).r;
    if (depth <= 0.0) return false;  // reversed Z: cleared to 0, nothing drawn here
    vec4 ar = texelFetch(u_albedo_roughness, px, 0);
    s.position = pixel_position(px, depth);
    unpack_normal_material(texelFetch(u_normal_material, px, 0), s.normal, s.metallic, s.material);
    s.albedo = ar.rgb;
    s.roughness = ar.a;
    s.opacity = 1.0;
    gbuffer_inputs(px, s);
    return true;
}
