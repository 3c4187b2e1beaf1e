#version 430
// Deferred lighting, fullscreen mode: one full-screen pass reads the
// G-buffer once per pixel and loops over all lights, with the same Surface, BRDF and light
// code as forward.frag.
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/gbuffer.glsl"
#include "common/brdf.glsl"
#include "common/lights.glsl"
#include "common/deferred.glsl"
#include "common/pixel_ambient.glsl"
#include "common/hdr_output.glsl"

// the depth test before the shader, though finite_hdr may write a storage buffer: the last
// draw of the half-rate loop shades only the pixels its estimate left (lighting_upsample.frag)
layout(early_fragment_tests) in;

uniform vec3 u_camera_position;
#if !LIGHT_PARTS
#if AOV_SPLITS
layout(location = 0)
#endif
out vec4 out_color;
#endif

void main() {
    ivec2 px = shaded_pixel();  // LIGHT_PARTS: every other pixel (common/light_rate.glsl)
    Surface s;
    if (!gbuffer_surface(px, s)) {
#if LIGHT_PARTS
        write_light_parts(vec3(0.0));
#else
        vec3 sky = dome_background_at(u_inverse_view_projection, u_size, gl_FragCoord.xy);
        out_color = vec4(finite_hdr(sky), 0.0);
#if AOV_SPLITS
        split_write(vec3(0.0), vec3(0.0), sky);
#endif
#endif
        return;
    }
#if LIGHT_PARTS
    // the lights alone, before the albedo and occlusion (the rest is lighting_upsample.frag's)
    Shading parts = loop_parts_shading(prepare_shading(s, normalize(u_camera_position - s.position)));
    vec3 sum = vec3(0.0);
    for (int i = 0; i < u_light_count; ++i) sum += shade_prepared(parts, s.position, lights[i], i);
    write_light_parts(sum);
#else
    float ao = occlusion_at(px);
    vec3 V = normalize(u_camera_position - s.position);
    Shading p = prepare_shading(s, V);
    out_color = vec4(finite_hdr(shade(s, u_camera_position) + pixel_ambient(s, p, px, ao)), 1.0);
#if AOV_SPLITS
    split_write(s.emissive, ambient_term(s) * ao, vec3(0.0));
#endif
#endif
}
