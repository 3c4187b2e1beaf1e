"""Whether a prim's own attributes can change over time, as USD says
(``UsdAttribute.ValueMightBeTimeVarying()``: more than one time sample, or one and a value clip
or spline that could add more; it can report a false "maybe" but never misses variation).
Shared by the static mesh cache and the skinned meshes' cache."""

from __future__ import annotations

from pxr import Usd

WALKED = ("xformOp", "visibility", "purpose")  # read by the scene walk every frame


def varies(attr: Usd.Attribute) -> bool:
    return attr.IsValid() and attr.ValueMightBeTimeVarying()


def own_attributes_vary(prim: Usd.Prim) -> bool:
    """Whether any authored attribute of ``prim`` but its transform, visibility and purpose
    (which the walk reads each frame) might vary."""
    return any(varies(a) for a in prim.GetAuthoredAttributes() if not a.GetName().startswith(WALKED))


def points_at(schema, time: Usd.TimeCode, velocity_base: Usd.TimeCode | None):
    """A UsdGeomPointBased's points at ``time``; with ``velocity_base`` (the frame of a scene
    read at a shutter time) and authored velocities, moved by them from the sample at or
    before it, as UsdGeomPointBased::ComputePointsAtTime does: a simulation cache whose
    topology changes between samples still moves within the shutter."""
    if velocity_base is not None and velocity_base != time and _velocities(schema).HasAuthoredValue():
        from pxr import UsdGeom

        moved = UsdGeom.PointBased(schema.GetPrim()).ComputePointsAtTime(time, velocity_base)
        if moved is not None:
            return moved
    return schema.GetPointsAttr().Get(time)


def moves_by_velocity(schema, velocity_base: Usd.TimeCode | None) -> bool:
    """Whether a scene read at a shutter time moves these points by their velocities (so a
    frame range's cache of static meshes must not answer for them)."""
    return velocity_base is not None and _velocities(schema).HasAuthoredValue()


def _velocities(schema) -> Usd.Attribute:
    """A UsdGeomPointBased's (or its prim's) velocities attribute."""
    return schema.GetAttribute("velocities") if isinstance(schema, Usd.Prim) else \
        schema.GetVelocitiesAttr()
