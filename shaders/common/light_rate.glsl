// The light loop at half rate (usdrender/passes/lighting.py, docs/lights.md "Shading rate"):
// with LIGHT_PARTS 1 the lighting program shades G-buffer pixel 2 t at fragment t and writes
// the light loop's parts apart (common/lights.glsl sums each light's diffuse part into
// loop_diffuse), for lighting_upsample.frag to bring to full resolution. Without it
// (every other program) fragment t shades pixel t and this file declares nothing else.
#ifndef LIGHT_PARTS
#define LIGHT_PARTS 0
#endif

// The G-buffer pixel this fragment shades: a macro, not a function, so that the compute
// shaders that include the BRDF (and so this file) never see gl_FragCoord.
#define shaded_pixel() (ivec2(gl_FragCoord.xy) * (LIGHT_PARTS != 0 ? 2 : 1))

#if LIGHT_PARTS
vec3 loop_diffuse = vec3(0.0);  // the lights' diffuse parts, summed (common/lights.glsl)
layout(location = 0) out vec4 out_light_diffuse;   // the diffuse light without the albedo
layout(location = 1) out vec4 out_light_specular;  // the specular light

// A pixel's parts from its Shading prepared with diffuse 1 and occlusion 1 (light_parts_shading)
// and the light loop's sum ``lights`` over it.
void write_light_parts(vec3 lights) {
    out_light_diffuse = vec4(loop_diffuse, 1.0);
    out_light_specular = vec4(lights - loop_diffuse, 1.0);
}
#endif
