// Fragment-side geometry inputs and the shading normal (back faces flipped or culled).
#include "common/scene.glsl"
#include "common/surface.glsl"
in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
in vec4 v_primvar;
flat in uint v_object;

// As Hydra Storm draws them (usdrecord): double-sided surfaces are lit from both sides;
// the back of a single-sided surface is drawn with its normal facing away, so it stays unlit.
vec3 shading_normal() {
    vec3 N = normalize(v_normal);
    return (!gl_FrontFacing && objects[v_object].info.y != 0u) ? -N : N;
}

// This fragment's Surface, from its object's material (needs surface.glsl).
Surface fragment_surface(vec3 N) {
    uvec4 info = objects[v_object].info;
    return surface_from_material(info.x, v_primvar, info.z, v_uv, v_world, N);
}
