#version 430
// The ids pass's opaque layer (usdrender/passes/ids.py): per sample the object (mesh group and
// instance) and the authored face of the surface the G-buffer or forward pass kept, as uint32;
// the CPU maps objects to primId, instanceId and the Cryptomatte names. It tests for the depth
// that pass drew (EQUAL, early), so each pixel is shaded once, cut-outs and transparent surfaces
// (absent from that depth) need no material, and nothing else is read.
layout(early_fragment_tests) in;
#include "common/id_faces.glsl"

flat in uint v_object;

layout(location = 0) out uvec2 out_ids;  // object + 1, elementId

void main() {
    out_ids = uvec2(v_object + 1u, element_id(v_object));
}
