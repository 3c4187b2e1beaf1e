// UsdPreviewSurface opacity. opacityThreshold > 0 makes a cutout: kept (and opaque) where
// opacity >= threshold (cut_out() in surface.glsl, texture- and primvar-aware). Otherwise
// opacity below 1 or a connected opacity (a texture or a primvar reader; Storm's translucent
// material tag) is transparent: the G-buffer and forward passes skip it and the transparent
// pass blends it over the lit image. Needs surface.glsl (textured(), PV_OPACITY).
#include "common/scene.glsl"
#include "common/surface.glsl"
bool is_transparent(uint material) {
    Material m = materials[material];
    return m.extra.y <= 0.0 && (m.diffuse_opacity.w < 1.0 || textured(TEX_OPACITY) ||
                                (uint(m.primvar.y) & PV_OPACITY) != 0u);
}
