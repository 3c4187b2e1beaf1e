// The domes' visibility (common/dome_visibility.glsl) of a G-buffer surface, for the point as
// the lighting pass prepares it (common/brdf.glsl, common/ibl.glsl): shaders/dome_occlusion.frag
// and shaders/dome_occlusion_refine.comp.
#include "common/deferred.glsl"
#include "common/dome_visibility.glsl"
uniform vec3 u_camera_position;

vec4 surface_dome_visibility(Surface s) {
    vec3 V = normalize(u_camera_position - s.position);
    return dome_visibility(s.position, s.normal, reflect(-V, s.normal), max(0.001, s.roughness));
}
