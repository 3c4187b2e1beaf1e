"""The shadow lookups' program variants chosen from the scene and the wiring
(shaders/common/lights.glsl, shaders/common/shadows.glsl), one function for every program that
filters shadow maps: the lighting pass's light loops and shadow AOV, the forward and
transparent passes, the shadow mask. A variant added here reaches all of them."""

from __future__ import annotations


def shadow_defines(context) -> dict[str, object]:
    """SHADOWS (common/lights.glsl): 1 where the pass's ``shadows`` input is wired, which it is
    only when the pass renders shadows and the scene has a light that casts; else the lookups
    are compiled out of the light loops. Decided per graph, from its scene features: a frame
    whose lights start or stop casting gets a new graph.

    With maps, TUBE_SHADOWS 1 (common/shadows.glsl: a CylinderLight's casters back-projected
    onto it) where the scene has a shadowed CylinderLight; left undefined elsewhere, so that
    the other scenes' programs are those without its code, which slowed their light loops."""
    if context.input("shadows") is None:
        return {"SHADOWS": 0}
    return {"SHADOWS": 1, **({"TUBE_SHADOWS": 1} if context.features.shadowed_tubes else {})}
