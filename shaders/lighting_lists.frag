#version 430
// Deferred lighting from per-cell light lists (tiled and clustered modes, and the benchmark's
// floor): emission, ambient, the domes and distant lights once per pixel, then only the sphere lights listed for
// this pixel's cell, each tested against the pixel before it is shaded. With VOLUMES the
// sphere lights were already summed by the light-volume draw into u_accumulated.
// COUNT_ONLY writes the number of lights that reach the pixel instead (for k_mean); FLOOR
// shades every listed light without the test (the benchmark's floor). REFINED reads the
// lists of 4 x 4 pixel blocks (tiled mode, see light_refine.comp) instead of the cells'; with
// FACING those hold only lights in front of a pixel, and COUNT_ONLY counts those. LIGHT_PARTS
// shades every other pixel's lights alone, their diffuse and specular parts apart
// (common/light_rate.glsl).
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/gbuffer.glsl"
#include "common/brdf.glsl"
#include "common/lights.glsl"
#include "common/deferred.glsl"
#include "common/light_grid.glsl"
#include "common/pixel_ambient.glsl"
#include "common/hdr_output.glsl"

// the depth test before the shader, though finite_hdr may write a storage buffer: the last
// draw of the half-rate loop shades only the pixels its estimate left (lighting_upsample.frag)
layout(early_fragment_tests) in;

uniform vec3 u_camera_position;
#if VOLUMES
uniform sampler2D u_accumulated;
#if AOV_SPLITS
uniform sampler2D u_accumulated_diffuse;  // the light volumes' diffuse parts and groups
uniform sampler2D u_accumulated_group0;
uniform sampler2D u_accumulated_group1;
uniform sampler2D u_accumulated_group2;
uniform sampler2D u_accumulated_group3;
#endif
#endif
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
    float ao = occlusion_at(px);
#if VOLUMES
    vec3 V = normalize(u_camera_position - s.position);
    Shading p = prepare_shading(s, V);
    vec3 ambient = pixel_ambient(s, p, px, ao);
    out_color = vec4(finite_hdr(shade_distant(s, V) + ambient + texelFetch(u_accumulated, px, 0).rgb),
                     1.0);
#if AOV_SPLITS
    vec3 groups[4] = vec3[4](texelFetch(u_accumulated_group0, px, 0).rgb,
                             texelFetch(u_accumulated_group1, px, 0).rgb,
                             texelFetch(u_accumulated_group2, px, 0).rgb,
                             texelFetch(u_accumulated_group3, px, 0).rgb);
    split_add_lights(texelFetch(u_accumulated, px, 0).rgb, texelFetch(u_accumulated_diffuse, px, 0).rgb,
                     groups);
    split_write(s.emissive, ambient_term(s) * ao, vec3(0.0));
#endif
#else
    float depth = -(u_view * vec4(s.position, 1.0)).z;
#if REFINED
    CellRange range = block_ranges[block_index(px)];
#define LIST block_lights
#else
    CellRange range = cell_ranges[cell_index(px / TILE_SIZE, slice_of(depth))];
#define LIST cell_lights
#endif
#if COUNT_ONLY
    uint reached = 0u;
    for (uint i = 0u; i < range.count; ++i) {
        Light light = lights[LIST[range.offset + i]];
        bool counts = light_reaches(light, s.position);
#if REFINED && FACING
        // some of the light's shape in front of the tangent plane
        counts = counts && dot(s.normal, light.position_kind.xyz - s.position) > -light.axis_u_extent.w;
#endif
        reached += counts ? 1u : 0u;
    }
    out_color = vec4(float(reached), 0.0, 0.0, 1.0);
#else
    Shading p = prepare_shading(s, normalize(u_camera_position - s.position));
#if LIGHT_PARTS
    // the lights alone, before the albedo and occlusion (the rest is lighting_upsample.frag's)
    p = loop_parts_shading(p);
    vec3 color = vec3(0.0);
#else
    vec3 color = s.emissive + pixel_ambient(s, p, px, ao);
#endif
    uint distant = uint(u_distant_count);
    // one loop for the distant lights and the cell's list: a second copy of the BRDF in a
    // second loop costs llvmpipe about 16 ms a 1080p frame even when it runs no iteration
    for (uint i = 0u; i < distant + range.count; ++i) {
        bool is_distant = i < distant;
        uint index = is_distant ? i : LIST[range.offset + i - distant];
        Light light = lights[index];
#if FLOOR
        color += shade_prepared(p, s.position, light, int(index));  // the benchmark's floor: every light reaches
#else
        // A light that does not reach the pixel adds exactly 0 (its window). llvmpipe, like
        // GPUs, skips the BRDF for a block of pixels none of which the light reaches, and runs
        // it masked where they disagree (a group vote making it uniform, a loop skipping to the
        // next reaching light, and scalarized list reads were all measured no faster).
        if (is_distant || light_reaches(light, s.position)) color += shade_prepared(p, s.position, light, int(index));
#endif
    }
#if LIGHT_PARTS
    write_light_parts(color);
#else
    out_color = vec4(finite_hdr(color), 1.0);
#endif
#if AOV_SPLITS
    split_write(s.emissive, ambient_term(s) * ao, vec3(0.0));
#endif
#endif
#endif
}
