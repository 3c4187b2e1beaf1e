// The pipeline's ``ambient`` option, kept for experiments: a uniform radiance A that a Lambert
// surface reflects as albedo * A. Diffuse only (no ambient specular); metals get none. The
// occlusion input (SSAO) multiplies this term and the domes' (common/ibl.glsl), nothing else.
// A stage's DomeLights are not this term: they are image-based lighting (common/ibl.glsl).
#include "common/scene.glsl"
#include "common/surface.glsl"
uniform vec3 u_ambient;

vec3 ambient_term(Surface s) {
    Material m = materials[s.material];
    float metallic = metallic_workflow(m) ? s.metallic : 0.0;
    return u_ambient * s.albedo * (1.0 - metallic) * s.occlusion;
}

// The ambient occlusion resource (the ssao pass's output) when the lighting pass names one.
uniform sampler2D u_occlusion;
uniform bool u_use_occlusion;

float occlusion_at(ivec2 px) {
    return u_use_occlusion ? texelFetch(u_occlusion, px, 0).r : 1.0;
}
