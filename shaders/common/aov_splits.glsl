// The lobe and light-group AOVs (usdrender/passes/common/aov_splits.py, docs/outputs.md): with
// AOV_SPLITS 1 the light loops also sum what they add by lobe (diffuse, specular) and by light
// group, into the extra outputs of the lighting, forward and dome-background programs. Without
// it (every render that asks for none of these AOVs) this file is empty and the programs are
// the same as without it.
//
// GROUP_SLOTS (0-4): how many light groups one draw writes, groups u_group_base ... + SLOTS-1;
// a pass with more groups draws again with the next base. Each light's group is its entry in
// the LightGroups buffer (one int per light, in the Lights buffer's order).
#include "common/light_rate.glsl"
#ifndef AOV_SPLITS
#define AOV_SPLITS 0
#endif
#if LIGHT_PARTS && !AOV_SPLITS
vec3 split_diffuse;  // the diffuse part of the last light result (brdf.glsl), for the loop's parts
#endif
#if AOV_SPLITS
#ifndef GROUP_SLOTS
#define GROUP_SLOTS 0
#endif
#ifndef SPLIT_VOLUMES
#define SPLIT_VOLUMES 0
#endif
layout(std430, binding = BINDING_LIGHT_GROUPS) readonly buffer LightGroups { int light_groups[]; };
uniform int u_group_base;
uniform int u_dome_group;     // the domes' group
uniform int u_default_group;  // emission, the ambient term

vec3 split_diffuse;  // the diffuse part of the last light or dome result (brdf.glsl, ibl.glsl)
vec3 split_lights = vec3(0.0);          // every light's result, summed
vec3 split_lights_diffuse = vec3(0.0);  // their diffuse parts
vec3 split_dome = vec3(0.0);
vec3 split_dome_diffuse = vec3(0.0);
vec3 split_indirect = vec3(0.0);  // the indirect light (common/indirect.glsl): not a lobe of
                                  // diffuse, its own AOV; in the default group
#if GROUP_SLOTS > 0
vec3 split_groups[GROUP_SLOTS] = vec3[GROUP_SLOTS](vec3(0.0)
#if GROUP_SLOTS > 1
    , vec3(0.0)
#endif
#if GROUP_SLOTS > 2
    , vec3(0.0)
#endif
#if GROUP_SLOTS > 3
    , vec3(0.0)
#endif
);
#endif

void split_to_group(int group, vec3 c) {
#if GROUP_SLOTS > 0
    int slot = group - u_group_base;
    if (slot >= 0 && slot < GROUP_SLOTS) split_groups[slot] += c;
#endif
}

// One light's result ``c`` (its diffuse part in split_diffuse), light ``index`` of the buffer.
void split_light(vec3 c, int index) {
    split_lights += c;
    split_lights_diffuse += split_diffuse;
    split_to_group(light_groups[index], c);
}

void split_dome_light(vec3 c) {
    split_dome += c;
    split_dome_diffuse += split_diffuse;
    split_to_group(u_dome_group, c);
}

// A sum of lights shaded earlier (the light volumes' accumulation targets): all, diffuse, and
// the groups of this draw's slots.
void split_add_lights(vec3 c, vec3 diffuse, vec3 groups[4]) {
    split_lights += c;
    split_lights_diffuse += diffuse;
#if GROUP_SLOTS > 0
    for (int k = 0; k < GROUP_SLOTS; ++k) split_groups[k] += groups[k];
#endif
}

// Like finite_hdr without counting (the beauty's write counts each pixel once).
vec3 split_finite(vec3 c) {
    return clamp(mix(c, vec3(0.0), isnan(c)), -4096.0, 4096.0);
}

#if SPLIT_VOLUMES
// the light-volume draw adds its light's result (location 0), diffuse part and groups into
// float targets, which the full-screen draw then reads (split_add_lights)
layout(location = 1) out vec4 out_diffuse;
#define GROUP_LOC0 2
#define GROUP_LOC1 3
#define GROUP_LOC2 4
#define GROUP_LOC3 5
#else
layout(location = 1) out vec4 out_diffuse;
layout(location = 2) out vec4 out_specular;
layout(location = 3) out vec4 out_emission;
#define GROUP_LOC0 4
#define GROUP_LOC1 5
#define GROUP_LOC2 6
#define GROUP_LOC3 7
#endif
#if GROUP_SLOTS > 0
layout(location = GROUP_LOC0) out vec4 out_group0;
#endif
#if GROUP_SLOTS > 1
layout(location = GROUP_LOC1) out vec4 out_group1;
#endif
#if GROUP_SLOTS > 2
layout(location = GROUP_LOC2) out vec4 out_group2;
#endif
#if GROUP_SLOTS > 3
layout(location = GROUP_LOC3) out vec4 out_group3;
#endif

void split_write_groups() {
#if GROUP_SLOTS > 0
    out_group0 = vec4(split_finite(split_groups[0]), 0.0);
#endif
#if GROUP_SLOTS > 1
    out_group1 = vec4(split_finite(split_groups[1]), 0.0);
#endif
#if GROUP_SLOTS > 2
    out_group2 = vec4(split_finite(split_groups[2]), 0.0);
#endif
#if GROUP_SLOTS > 3
    out_group3 = vec4(split_finite(split_groups[3]), 0.0);
#endif
}

#if SPLIT_VOLUMES
void split_write_volume() {
    out_diffuse = vec4(split_lights_diffuse, 0.0);
    split_write_groups();
}
#else
// The split outputs of a pixel whose lights and domes were summed above, with its surface's
// ``emission`` and the ``ambient`` term (diffuse; both in the default group) and ``sky``, the
// domes seen as the background (emission, in the domes' group).
void split_write(vec3 emission, vec3 ambient, vec3 sky) {
    vec3 diffuse = split_lights_diffuse + split_dome_diffuse + ambient;
    vec3 specular = (split_lights - split_lights_diffuse) + (split_dome - split_dome_diffuse);
    out_diffuse = vec4(split_finite(diffuse), 0.0);
    out_specular = vec4(split_finite(specular), 0.0);
    out_emission = vec4(split_finite(emission + sky), 0.0);
    split_to_group(u_default_group, emission + ambient + split_indirect);
    split_to_group(u_dome_group, sky);
    split_write_groups();
}
#endif
#endif
