#version 430
// The ids pass's transparent layer (usdrender/passes/ids.py): the transparent surfaces in front
// of the opaque depth, drawn back to front so the nearest is written last, with their opacity.
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/opacity.glsl"
#include "common/fragment_input.glsl"
#include "common/id_faces.glsl"

layout(location = 0) out uvec4 out_ids;  // object + 1, elementId, opacity bits, 0

void main() {
    if (!is_transparent(objects[v_object].info.x)) discard;
    float opacity = clamp(fragment_surface(shading_normal()).opacity, 0.0, 1.0);
    out_ids = uvec4(v_object + 1u, element_id(v_object), floatBitsToUint(opacity), 0u);
}
