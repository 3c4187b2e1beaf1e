#version 430
// Reflective shadow maps (Dachsbacher & Stamminger 2005; usdrender/gpu/indirect_maps.py): what
// one shadowed light sees, drawn with geometry.vert from the light's view. Each texel is a
// virtual point light: the surface's position, its normal turned toward the light, and the
// flux it reflects diffusely, albedo x the light's power through the texel (all of which lands
// there: the first surface the light sees is lit, so the maps are shadowed by construction).
#include "common/scene.glsl"
#include "common/surface.glsl"
#include "common/light_range.glsl"
#include "common/area_lights.glsl"
#include "common/diffuse_albedo.glsl"

in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
in vec4 v_primvar;
flat in uint v_object;

uniform int u_light_row;      // the light's row in the Lights buffer
uniform vec3 u_intensity;     // irradiance (distant) or intensity along the light's axis
uniform bool u_ortho;
uniform float u_texel_area;   // world area of a texel (ortho) or its solid angle on the axis
uniform vec3 u_axis;          // a perspective view's forward direction

layout(location = 0) out vec4 out_position;  // xyz, w: the texel's area on the surface
layout(location = 1) out vec4 out_normal;
layout(location = 2) out vec4 out_flux;

// The intensity toward unit direction e (from the light's centre) relative to u_intensity:
// a one-sided rect or disk emits as cos, a cylinder's silhouette shrinks as sin off its axis,
// times the shaping and the range window of every lighting path.
vec3 emission_factor(Light light, LightDetail detail, vec3 e, float d2) {
    int kind = light_kind(light);
    vec3 f = vec3(1.0);
    if (kind == LIGHT_RECT || kind == LIGHT_DISK) f = vec3(max(0.0, dot(e, light.direction_radius.xyz)));
    if (kind == LIGHT_CYLINDER) f = vec3(length(cross(e, normalize(light.axis_u_extent.xyz))));
    f *= range_window(d2, light_bound2(light));
    if (light_has(light, LIGHT_SHAPED)) f *= light_shaping(light, detail, e, sqrt(d2));
    return f;
}

void main() {
    Light light = lights[u_light_row];
    LightDetail detail = light_details[u_light_row];
    vec3 toward;        // from the surface to the light
    vec3 incident;      // the light's power through this texel
    float across;       // the texel's area across the light's rays
    if (u_ortho) {
        toward = -light.direction_radius.xyz;
        across = u_texel_area;
        incident = u_intensity * across;
    } else {
        vec3 e = v_world - light.position_kind.xyz;
        float d2 = max(dot(e, e), 1e-12);
        e *= inversesqrt(d2);
        float c = max(dot(e, u_axis), 0.0);
        float solid_angle = u_texel_area * c * c * c;
        toward = -e;
        across = solid_angle * d2;
        incident = u_intensity * solid_angle * emission_factor(light, detail, e, d2);
    }
    vec3 N = normalize(v_normal);
    if (dot(N, toward) < 0.0) N = -N;  // the side the light sees reflects
    vec3 albedo = diffuse_albedo(v_object, v_primvar);
    // a grazing surface's texel is long; the gather only uses this area to bound the near field
    float area = across / max(dot(N, toward), 0.25);
    out_position = vec4(v_world, area);
    out_normal = vec4(N, 0.0);
    out_flux = vec4(albedo * incident * detail.weights.x, 0.0);
}
