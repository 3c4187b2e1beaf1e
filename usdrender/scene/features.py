"""What a scene asks of the passes beyond their parameters. The frame graph is wired with
these: shader variants are chosen from them, and a frame whose features differ from its
graph's gets a new graph."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SceneFeatures:
    """None instead of these while a pipeline is validated without a scene: passes then
    declare everything they might need."""

    extended_gbuffer: bool = False  # a material textures an input the lean G-buffer lacks
    casting_lights: bool = False  # a light asks for shadows: shading passes compile lookups in
    # the pipeline has no pass that draws transparent surfaces, so every pass that draws the
    # scene draws them opaque (and they cast shadows)
    transparent_opaque: bool = False


def needs_extended(scene) -> bool:
    """Whether a material reads per pixel (a texture, a primvar) an input the lean G-buffer
    targets do not hold."""
    from usdrender.scene.materials import EXTENDED_INPUTS

    return any(m.per_pixel(name) for m in scene.materials for name in EXTENDED_INPUTS)


def scene_features(scene, draws_transparent: bool) -> SceneFeatures:
    """``draws_transparent``: the pipeline has a pass that draws transparent surfaces."""
    enabled = scene.lights.shadow_enable
    return SceneFeatures(extended_gbuffer=needs_extended(scene),
                         casting_lights=enabled is not None and bool((enabled > 0.0).any()),
                         transparent_opaque=not draws_transparent)
