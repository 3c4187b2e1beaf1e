// The UsdPreviewSurface inputs the lean G-buffer does not store, for one pixel: from the
// three extended targets when a material textures them or reads them from a primvar
// (EXTENDED_GBUFFER, see passes/gbuffer.py), else the material's constants. Shared by every
// pass that rebuilds surfaces from the G-buffer. Needs scene.glsl and surface.glsl.
#include "common/scene.glsl"
#include "common/surface.glsl"
#ifdef EXTENDED_GBUFFER
uniform sampler2D u_emissive_occlusion;
uniform sampler2D u_specular_ior;
uniform sampler2D u_clearcoat;
#endif

void gbuffer_inputs(ivec2 px, inout Surface s) {
#ifdef EXTENDED_GBUFFER
    vec4 eo = texelFetch(u_emissive_occlusion, px, 0);
    vec4 si = texelFetch(u_specular_ior, px, 0);
    vec2 cc = texelFetch(u_clearcoat, px, 0).rg;
    s.emissive = eo.rgb;
    s.occlusion = eo.a;
    s.specular = si.rgb;
    s.ior = si.a;
    s.clearcoat = cc.x;
    s.clearcoat_roughness = cc.y;
#else
    Material m = materials[s.material];
    s.emissive = m.emissive_ior.rgb;
    s.occlusion = m.extra.x;
    s.specular = m.specular_workflow.rgb;
    s.ior = m.emissive_ior.w;
    s.clearcoat = m.params.z;
    s.clearcoat_roughness = m.params.w;
#endif
}
