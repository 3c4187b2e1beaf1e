#version 430
// The ids pass (usdrender/passes/ids.py): per sample the object (mesh group and instance) and
// the authored face of the surface the G-buffer or forward pass kept, as uint32; the CPU maps
// objects to primId, instanceId and the Cryptomatte names. Layer 0 (u_layer = 0) tests for the
// depth that pass drew (EQUAL, so each pixel is shaded once and cut-outs need no material);
// layer 1 draws the transparent surfaces in front of it, back to front, with their opacity.
#ifdef OPAQUE_LAYER
layout(early_fragment_tests) in;
#endif
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/opacity.glsl"
#include "common/fragment_input.glsl"

// each object's first triangle in TriangleFaces, and the authored face of every triangle
layout(std430, binding = BINDING_OBJECT_IDS) readonly buffer ObjectIds { uint first_triangle[]; };
layout(std430, binding = BINDING_TRIANGLE_FACES) readonly buffer TriangleFaces { uint faces[]; };

layout(location = 0) out uvec4 out_ids;  // object + 1, elementId, opacity bits (layer 1), 0

void main() {
    uint material = objects[v_object].info.x;
    bool transparent = is_transparent(material) && !u_transparent_opaque;
    float opacity = 1.0;
#ifdef OPAQUE_LAYER
    if (transparent) discard;
#else
    if (!transparent) discard;
    opacity = clamp(fragment_surface(shading_normal()).opacity, 0.0, 1.0);
#endif
    // gl_PrimitiveID counts the triangles of this draw command's instance from 0
    uint element = faces[first_triangle[v_object] + uint(gl_PrimitiveID)];
    out_ids = uvec4(v_object + 1u, element, floatBitsToUint(opacity), 0u);
}
