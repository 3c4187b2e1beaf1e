#version 430
// The dome_occlusion AOV: the visibility the lighting pass takes at each G-buffer pixel (the
// resolved one upsampled, a sharp lobe's reflection ray per pixel: common/dome_resolved.glsl,
// DOME_OCCLUSION 2); 1 where nothing was drawn.
#include "common/camera.glsl"
#include "common/dome_surface.glsl"
out vec4 out_visibility;

void main() {
    Surface s;
    out_visibility = gbuffer_surface(ivec2(gl_FragCoord.xy), s) ? surface_dome_visibility(s) : vec4(1.0);
}
