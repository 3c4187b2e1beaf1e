#version 430
// The light loop's half-rate estimate (usdrender/passes/lighting.py, docs/lights.md "Shading
// rate"): pixel p takes the bilinear mix of the light loop's parts at its up to four nearest
// half-rate samples (pixels 2 q, lighting_lists.frag / lighting.frag with LIGHT_PARTS: the
// diffuse light without the albedo, the specular light, both before the material's
// occlusion) times its own albedo's lobe and occlusion, where lighting_cells.frag found the
// samples and p on one surface with one set of shading inputs and the light a smooth ramp
// there; then adds what is shaded per pixel (emission, the
// ambient, the domes, the indirect light). Elsewhere it discards; the depth it writes with
// each estimate keeps the last draw, the full loop, to the other pixels (llvmpipe tests depth
// before a shader that declares early fragment tests, and skips a block whose pixels all fail).
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/gbuffer.glsl"
#include "common/brdf.glsl"
#include "common/lights.glsl"
#include "common/deferred.glsl"
#include "common/pixel_ambient.glsl"
#include "common/hdr_output.glsl"
#include "common/coarse_select.glsl"

uniform vec3 u_camera_position;
uniform sampler2D u_light_diffuse;   // the parts at half rate (linear filtering): texel q is pixel 2 q
uniform sampler2D u_light_specular;
uniform sampler2D u_light_cells;     // which pixels take the estimate (lighting_cells.frag)
out vec4 out_color;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    ivec2 q, q1;
    vec2 f;
    // past the frame's last sample lighting_cells.frag gave the pixel to the full loop
    coarse_samples(px, textureSize(u_light_diffuse, 0), q, q1, f);
    ivec2 odd = q1 - q;  // 1 where the pixel lies between two samples along that axis
    if (odd != ivec2(0)) {  // else its own sample
        vec4 cell = texelFetch(u_light_cells, q, 0);
        if ((odd.y == 0 ? cell.r : odd.x == 0 ? cell.g : cell.b) < 0.5) discard;  // the full loop's
    }
    Surface s;
    if (!gbuffer_surface(px, s)) {
        out_color = vec4(finite_hdr(dome_background_at(u_inverse_view_projection, u_size, gl_FragCoord.xy)), 0.0);
        return;
    }
    // the bilinear mix of the samples around (weights 0 or 1/2: filtered exactly)
    vec2 at = (vec2(q) + f + 0.5) / vec2(textureSize(u_light_diffuse, 0));
    vec3 diffuse = textureLod(u_light_diffuse, at, 0.0).rgb;
    vec3 specular = textureLod(u_light_specular, at, 0.0).rgb;
    float ao = occlusion_at(px);
    Shading p = prepare_shading(s, normalize(u_camera_position - s.position));
    vec3 base = s.emissive + pixel_ambient(s, p, px, ao);
    float occlusion = BLINN_PHONG != 0 ? 1.0 : p.occlusion;
    // the albedo's lobe (blinn_phong: the albedo) times the diffuse light, plus the specular
    out_color = vec4(finite_hdr(base + occlusion * (p.diffuse * diffuse + specular)), 1.0);
}
