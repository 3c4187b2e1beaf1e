// View-space z from window depth, inverting the projection's z and w rows (cheaper than the
// inverse matrix; our projections have no skew, see scene/camera.py).
#include "common/camera.glsl"

float view_z(float depth) {
    mat4 p = u_projection;
    return (p[3][2] - depth * p[3][3]) / (depth * p[2][3] - p[2][2]);
}
