#version 430
// Shadow maps are depth only: the framebuffer has no colour target, and common/shadows.glsl
// turns the window depth back into a distance (ShadowMap.linear).
void main() {}
