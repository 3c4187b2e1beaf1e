// Scene data in SSBOs; layouts match usdrender/gpu/scene_buffers.py (std430), binding points
// come from usdrender/gpu/binder.py BUFFER_BINDINGS.
struct Object {
    mat4 model;
    mat4 normal_matrix;
    uvec4 info;  // x: material index, y: double sided, z: PRIMVAR_RGB | PRIMVAR_A (surface.glsl),
                 // w: the channels of ``primvar`` that replace the vertex primvar (same bits)
    vec4 primvar;  // per-instance primvar (points' per-point values, inherited from instance roots)
};
layout(std430, binding = BINDING_OBJECTS) readonly buffer Objects { Object objects[]; };

struct Material {
    vec4 diffuse_opacity;
    vec4 emissive_ior;
    vec4 specular_workflow;  // rgb: specularColor, w: 0 metallic workflow, 1 specular workflow,
                             // 2 metallic workflow whose dielectric lobe rgb tints (MaterialX)
    vec4 params;             // metallic, roughness, clearcoat, clearcoatRoughness
    vec4 extra;              // occlusion, opacityThreshold, MaterialX graph + 1 (0: none),
                             // flags (opacity.glsl MATERIAL_GRAPH_OPACITY)
    vec4 primvar;            // x, y: PV_* bits of the inputs the vertex primvar's rgb, a feed;
                             // z: camera exposure, for primvar emission
};
layout(std430, binding = BINDING_MATERIALS) readonly buffer Materials { Material materials[]; };

bool metallic_workflow(Material m) { return abs(m.specular_workflow.w - 1.0) > 0.5; }

// Lights (docs/lights.md); rows packed by usdrender/gpu/scene_buffers.py pack_lights(). Every
// light loop reads Light; only lights that need them read their LightDetail (same index): on
// llvmpipe each member read is a gather, and the loop's cost follows the bytes it reads.
const int LIGHT_DISTANT = 0;
const int LIGHT_SPHERE = 1;
const int LIGHT_RECT = 2;
const int LIGHT_DISK = 3;
const int LIGHT_CYLINDER = 4;
const int LIGHT_SHAPED = 8;     // flags added to the kind: ShapingAPI cone, focus or IES
const int LIGHT_WEIGHTED = 16;  // inputs:diffuse or inputs:specular other than 1
const int LIGHT_SHADOWED = 32;  // has shadow maps this frame (LightDetail weights.w: its record)
const int LIGHT_POSITIONAL = 64;  // a distant light shining from its position: along the
                                  // direction to it from each point, without falloff (Storm's
                                  // camera light)
struct Light {
    vec4 position_kind;     // xyz: world position (the shape's centre), w: kind + flags
    vec4 direction_radius;  // xyz: direction light travels (local -Z), w: sphere or cylinder
                            // radius (a sphere of radius 0 is a point)
    vec4 radiance;          // rgb: radiance L times colour (area lights), intensity I (a point)
                            // or irradiance E (distant); w: intensity per unit radiance (the
                            // projected area, 1 for a point) times the shaping's peak
    vec4 axis_u_extent;     // xyz: local X scaled to half the size, w: radius of the sphere
                            // around the centre that holds the shape (0 for sphere lights)
};
layout(std430, binding = BINDING_LIGHTS) readonly buffer Lights { Light lights[]; };
struct LightDetail {
    vec4 axis_v_texture;    // xyz: local Y scaled to half the size, w: texture layer or -1
    vec4 cone_focus_ies;    // x: cone cutoff, y: where its smooth fall starts (radians, > pi:
                            // no cone), z: focus exponent, w: IES layer or -1
    vec4 focus_tint_scale;  // rgb: focus tint, w: IES angleScale
    vec4 weights;           // x: inputs:diffuse, y: inputs:specular, z: IES scale (1 / power
                            // with shaping:ies:normalize), w: ShadowLight index
                            // (common/shadows.glsl), -1: unshadowed
};
layout(std430, binding = BINDING_LIGHT_DETAILS) readonly buffer LightDetails {
    LightDetail light_details[];
};

int light_kind(Light light) {
    return int(light.position_kind.w) & 7;
}

bool light_has(Light light, int flag) {
    return (int(light.position_kind.w) & flag) != 0;
}

// LIGHT_PATHS: the code paths of the light loops that the scene's lights and materials take
// (usdrender/scene/features.py light_paths); the others are compiled out: on llvmpipe their
// code slows the loop even where no light takes it (docs/lights.md, "Code paths compiled per
// scene"). Undefined: all of them.
#ifndef LIGHT_PATHS
#define LIGHT_PATHS 1023
#endif
#define PATH_POINT 1
#define PATH_SPHERE 2
#define PATH_RECT 4
#define PATH_DISK 8
#define PATH_CYLINDER 16
#define PATH_SHAPING 32
#define PATH_IES 64
#define PATH_RECT_TEXTURE 128
#define PATH_WEIGHTED 256
#define PATH_COAT 512
#define PATH_AREA (PATH_SPHERE | PATH_RECT | PATH_DISK | PATH_CYLINDER)
#define HAS_PATH(bits) ((LIGHT_PATHS & (bits)) != 0)

uniform int u_light_count;
uniform int u_distant_count;  // lights [0, u_distant_count) are distant (sorted on upload)
