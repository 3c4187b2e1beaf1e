// MaterialX pattern graphs, evaluated per pixel: the G-buffer, forward and transparent passes
// replace this file with the scene's generated cases (usdrender/gpu/material_graphs.py); other
// programs keep this one, which drives nothing. surface.glsl declares it and includes it last.
#include "common/surface.glsl"
void evaluate_graph(int graph, vec2 st, vec3 P, vec3 N, vec4 primvar, uint primvar_valid,
                    float exposure, inout Surface s) {
}
