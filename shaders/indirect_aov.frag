#version 430
// The `indirect` AOV of the lighting pass: the same term its shading adds to each pixel
// (common/indirect_deferred.glsl), drawn when the AOV is asked for.
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/gbuffer.glsl"
#include "common/brdf.glsl"
#include "common/lights.glsl"
#include "common/deferred.glsl"
#include "common/indirect_deferred.glsl"

uniform vec3 u_camera_position;
out vec4 out_color;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    Surface s;
    if (!gbuffer_surface(px, s)) {
        out_color = vec4(0.0);
        return;
    }
    Shading p = prepare_shading(s, normalize(u_camera_position - s.position));
    out_color = vec4(indirect_at_pixel(p, px), 0.0);
}
