#version 430
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/opacity.glsl"
#include "common/gbuffer.glsl"
#include "common/fragment_input.glsl"

layout(location = 0) out uvec4 out_normal_material;
layout(location = 1) out vec4 out_albedo_roughness;
// attached only when some material textures an input the first two targets lack
layout(location = 2) out vec4 out_emissive_occlusion;
layout(location = 3) out vec4 out_specular_ior;
layout(location = 4) out vec2 out_clearcoat;

void main() {
    vec3 N = shading_normal();
    uint material = objects[v_object].info.x;
    // transparent surfaces are drawn by the transparent pass (or opaque, in pipelines that have
    // none: u_transparent_opaque); cutouts are masked below
    if (is_transparent(material) && !u_transparent_opaque) discard;
    Surface s = fragment_surface(N);
    if (cut_out(s)) discard;
    out_normal_material = pack_normal_material(s.normal, s.metallic, material);
    out_albedo_roughness = vec4(s.albedo, s.roughness);
    out_emissive_occlusion = vec4(s.emissive, s.occlusion);
    out_specular_ior = vec4(s.specular, s.ior);
    out_clearcoat = vec2(s.clearcoat, s.clearcoat_roughness);
}
