#version 430
// The ids pass (usdrender/passes/ids.py): per sample the IDs of the nearest surface, as uint32.
// Layer 0 draws the opaque surfaces; layer 1 (u_layer = 1) the nearest transparent surface in
// front of them, with its opacity, which Cryptomatte weighs the two by.
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/opacity.glsl"
#include "common/fragment_input.glsl"

struct ObjectId {
    uvec4 ids;    // primId, instanceId, the object's first triangle in TriangleFaces, 0
    uvec4 names;  // Cryptomatte IDs (float bits) of its prim, material and asset; 0
};
layout(std430, binding = BINDING_OBJECT_IDS) readonly buffer ObjectIds { ObjectId object_ids[]; };
// the authored face of every triangle of every mesh (elementId)
layout(std430, binding = BINDING_TRIANGLE_FACES) readonly buffer TriangleFaces { uint faces[]; };

uniform int u_layer;

layout(location = 0) out uvec4 out_ids;    // primId, instanceId, elementId, CryptoObject
layout(location = 1) out uvec4 out_names;  // CryptoMaterial, CryptoAsset, opacity bits, 0

void main() {
    uint material = objects[v_object].info.x;
    bool transparent = is_transparent(material) && !u_transparent_opaque;
    if (transparent != (u_layer == 1)) discard;
    float opacity = 1.0;
    // only cutouts and transparent surfaces evaluate their material (its opacity)
    if (transparent || materials[material].extra.y > 0.0) {
        Surface s = fragment_surface(shading_normal());
        if (cut_out(s)) discard;
        opacity = transparent ? clamp(s.opacity, 0.0, 1.0) : 1.0;
    }
    ObjectId o = object_ids[v_object];
    // gl_PrimitiveID counts the triangles of this draw command's instance from 0
    uint element = faces[o.ids.z + uint(gl_PrimitiveID)];
    out_ids = uvec4(o.ids.x, o.ids.y, element, o.names.x);
    out_names = uvec4(o.names.y, o.names.z, floatBitsToUint(opacity), 0u);
}
