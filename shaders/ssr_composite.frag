#version 430
// Adds the traced reflections (brought to full resolution by depth, common/upsample.glsl)
// to the HDR image, weighted by the material's Schlick Fresnel at n.v (UsdPreviewSurface's
// F0/F90, common/brdf.glsl), the fades, a roughness fade and the surface's occlusion.
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/gbuffer.glsl"
#include "common/brdf.glsl"
#include "common/view_space.glsl"
#include "common/upsample.glsl"
#include "common/gbuffer_inputs.glsl"
#include "common/hdr_output.glsl"

uniform sampler2D u_albedo_roughness;
uniform sampler2D u_trace;  // rgb: reflected colour, a: fades (0: no hit)
uniform sampler2D u_source;  // the image the reflections are added onto (its copy is the target)
uniform int u_scale;
uniform float u_max_roughness;

out vec4 out_hdr;

void main() {
    // The pass has copied the source image here; this adds the reflection (blending ONE, ONE)
    // and discards pixels that get none: llvmpipe skips a block whose pixels all discard.
    ivec2 px = ivec2(gl_FragCoord.xy);
    float d = texelFetch(u_depth, px, 0).r;
    if (d <= 0.0) discard;
    vec4 ar = texelFetch(u_albedo_roughness, px, 0);
    float rough_fade = 1.0 - smoothstep(0.5 * u_max_roughness, u_max_roughness, ar.a);
    if (rough_fade <= 0.0) discard;
    float z = view_z(d);
    vec4 reflection = upsample(u_trace, u_depth, px, u_scale, z);
    float fade = reflection.a * rough_fade;
    if (fade <= 0.0) discard;
    Surface s;
    s.position = view_position(px);
    s.normal = view_normal(px, s.metallic, s.material);
    s.albedo = ar.rgb;
    s.roughness = ar.a;
    gbuffer_inputs(px, s);
    vec3 f0, f90;
    Material m = materials[s.material];
    specular_colors(s, m, f0, f90);
    vec3 F = mix(f0, f90, schlick_fresnel(max(dot(s.normal, -normalize(s.position)), 0.0)));
    // added by blending: limited so that the sum stays within HDR_MAX
    vec3 below = max(vec3(HDR_MAX) - texelFetch(u_source, px, 0).rgb, vec3(0.0));
    out_hdr = vec4(min(finite_hdr(F * fade * reflection.rgb * s.occlusion), below), 0.0);
}
