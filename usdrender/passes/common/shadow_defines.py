"""The shadow lookups' program variants chosen from the scene (shaders/common/shadows.glsl),
shared by every pass that compiles them: the lighting pass's light loops and shadow AOV, the
forward and transparent passes, the shadow mask."""

from __future__ import annotations


def tube_shadow_defines(context) -> dict[str, object]:
    """TUBE_SHADOWS 1 (shaders/common/shadows.glsl: a CylinderLight's casters back-projected
    onto it) where the scene has a shadowed CylinderLight; left undefined elsewhere, so that
    the other scenes' programs are those without its code, which slowed their light loops."""
    return {"TUBE_SHADOWS": 1} if context.features.shadowed_tubes else {}
