// The ids pass's tables (usdrender/passes/ids.py): each object's first triangle in the face
// table, and the authored face of every triangle of every mesh (elementId).
layout(std430, binding = BINDING_OBJECT_IDS) readonly buffer ObjectIds { uint first_triangle[]; };
layout(std430, binding = BINDING_TRIANGLE_FACES) readonly buffer TriangleFaces { uint faces[]; };

// gl_PrimitiveID counts the triangles of one draw command's instance from 0
uint element_id(uint object) {
    return faces[first_triangle[object] + uint(gl_PrimitiveID)];
}
