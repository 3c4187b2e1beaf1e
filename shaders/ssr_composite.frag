#version 430
// Adds the traced reflections (brought to full resolution and filtered, common/ssr_filter.glsl)
// to the HDR image, weighted by the material's Schlick Fresnel at n.v (UsdPreviewSurface's
// F0/F90, common/brdf.glsl), the fades, a roughness fade and the surface's occlusion. Where a
// ray hits, its reflection replaces the domes' (common/ibl.glsl) base-lobe reflection that the
// lighting pass added: the hit geometry hides that part of the sky. With DOME_SPECULAR_IN the
// lighting pass wrote that term per pixel (common/ibl.glsl's dome_specular); else (the forward
// pass, a lighting pass that does not write it) it is evaluated again here, occluded as the
// lighting pass took it (the dome_occlusion pass's resolved visibility, or the maps per pixel
// with the sharp lobe's ray marched again: common/dome_visibility.glsl). Both leave out the
// AO's specular occlusion (SSR does not read AO), and never take more than the pixel has.
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/gbuffer.glsl"
#include "common/brdf.glsl"
#include "common/view_space.glsl"
#include "common/upsample.glsl"
#include "common/ssr_filter.glsl"
#include "common/gbuffer_inputs.glsl"
#include "common/ibl.glsl"
#include "common/hdr_output.glsl"

uniform sampler2D u_albedo_roughness;
uniform sampler2D u_trace;  // rgb: reflected colour, a: fades (0: no hit)
uniform sampler2D u_source;  // the lit image this adds onto
uniform int u_scale;
uniform float u_max_roughness;
uniform int u_filter_radius;  // trace texels; 0: the joint bilateral upsample alone
#ifndef DOME_SPECULAR_IN
#define DOME_SPECULAR_IN 0
#endif
#if DOME_SPECULAR_IN
uniform sampler2D u_dome_specular;  // the domes' base-lobe reflection the lighting pass added
#endif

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
    Surface s;
    s.position = view_position(px);
    s.normal = view_normal(px, s.metallic, s.material);
    // the filter's width grows with the roughness up to the radius at max_roughness; below half
    // a texel (near-mirrors, whose reflected edges are sharp) the four nearest texels alone
    float sigma = float(1 + u_filter_radius) * ar.a / u_max_roughness;
    vec4 reflection = u_filter_radius > 0 && sigma >= 0.5
        ? filtered_reflection(u_trace, u_depth, px, u_scale, z, s.normal, sigma, u_filter_radius)
        : upsample(u_trace, u_depth, px, u_scale, z);
    float fade = reflection.a * rough_fade;
    if (fade <= 0.0) discard;
    s.albedo = ar.rgb;
    s.roughness = ar.a;
    gbuffer_inputs(px, s);
    vec3 f0, f90;
    Material m = materials[s.material];
    specular_colors(s, m, f0, f90);
    vec3 V = -normalize(s.position);
    float n_dot_v = max(dot(s.normal, V), 0.0);
    vec3 F = mix(f0, f90, schlick_fresnel(n_dot_v));
    vec3 source = texelFetch(u_source, px, 0).rgb;
#if DOME_SPECULAR_IN
    vec3 hidden = min(fade * texelFetch(u_dome_specular, px, 0).rgb, source);
#else
    vec3 hidden = vec3(0.0);
    if (u_dome_enabled) {
        float roughness = max(0.001, s.roughness);
        vec2 ab = texture(u_dome_brdf, vec2(n_dot_v, roughness)).rg;
        mat3 to_world = transpose(mat3(u_view));
        vec3 R = to_world * reflect(-V, s.normal);
        vec3 P = to_world * (s.position - u_view[3].xyz);
        float visible = dome_visibility(P, to_world * s.normal, R, roughness).w;
        // and what the lighting pass added where a sharp reflection met a caster
        hidden = (dome_prefiltered(R, roughness) * visible + dome_reflected_occluder * u_dome_specular_scale)
               * (f0 * ab.x + f90 * ab.y) * s.occlusion;
        hidden = min(fade * hidden, source);
    }
#endif
    // added by blending: limited so that the sum stays within HDR_MAX
    vec3 below = max(vec3(HDR_MAX) - source, vec3(0.0));
    out_hdr = vec4(min(finite_hdr(F * fade * reflection.rgb * s.occlusion - hidden), below), 0.0);
}
