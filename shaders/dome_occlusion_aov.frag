#version 430
// The dome_occlusion AOV: the resolved visibility at the G-buffer's resolution, upsampled as
// the lighting pass reads it (common/dome_resolved.glsl, DOME_OCCLUSION 2); 1 where nothing was drawn.
#include "common/dome_visibility.glsl"
out vec4 out_visibility;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec3 n;
    float metallic;
    uint material;
    unpack_normal_material(texelFetch(u_normal_material, px, 0), n, metallic, material);
    out_visibility = texelFetch(u_depth, px, 0).r > 0.0 ? dome_visibility(vec3(0.0), n, vec3(0.0), 0.0) : vec4(1.0);
}
