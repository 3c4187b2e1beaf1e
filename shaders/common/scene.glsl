// Scene data in SSBOs; layouts match usdrender/gpu/scene_buffers.py (std430), binding points
// come from usdrender/gpu/binder.py BUFFER_BINDINGS.
struct Object {
    mat4 model;
    mat4 normal_matrix;
    uvec4 info;  // x: material index, y: double sided, z: PRIMVAR_RGB | PRIMVAR_A (surface.glsl)
};
layout(std430, binding = BINDING_OBJECTS) readonly buffer Objects { Object objects[]; };

struct Material {
    vec4 diffuse_opacity;
    vec4 emissive_ior;
    vec4 specular_workflow;  // rgb: specularColor, w: useSpecularWorkflow
    vec4 params;             // metallic, roughness, clearcoat, clearcoatRoughness
    vec4 extra;              // occlusion, opacityThreshold
    vec4 primvar;            // x, y: PV_* bits of the inputs the vertex primvar's rgb, a feed;
                             // z: camera exposure, for primvar emission
};
layout(std430, binding = BINDING_MATERIALS) readonly buffer Materials { Material materials[]; };

const int LIGHT_DISTANT = 0;
const int LIGHT_SPHERE = 1;
struct Light {
    vec4 position_kind;     // xyz: world position, w: kind
    vec4 direction_radius;  // xyz: direction light travels, w: radius
    vec4 radiance;          // rgb: irradiance (distant) or intensity (sphere) times colour
};
layout(std430, binding = BINDING_LIGHTS) readonly buffer Lights { Light lights[]; };
uniform int u_light_count;
uniform int u_distant_count;  // lights [0, u_distant_count) are distant (sorted on upload)
