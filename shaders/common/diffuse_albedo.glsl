// The diffuse albedo a surface bounces light with, from its material's constant diffuseColor
// or its primvar reader's value (textures are not read: docs/lights.md "Indirect light"); a
// metal reflects none diffusely. Shared by the reflective shadow maps (shaders/rsm.frag) and
// the faces the dome's visibility maps light (shaders/dome_faces.frag), as
// usdrender/scene/radiosity.py's _albedo takes it for the surfels.
#include "common/scene.glsl"
#include "common/surface.glsl"

vec3 diffuse_albedo(uint object, vec4 primvar) {
    Object o = objects[object];
    Material m = materials[o.info.x];
    uint rgb = (o.info.z & PRIMVAR_RGB) != 0u ? uint(m.primvar.x) : 0u;
    vec3 albedo = (rgb & PV_DIFFUSE) != 0u ? primvar.rgb : m.diffuse_opacity.rgb;
    albedo = clamp(albedo, 0.0, 1.0);
    if (metallic_workflow(m)) albedo *= 1.0 - clamp(m.params.x, 0.0, 1.0);
    return albedo;
}
