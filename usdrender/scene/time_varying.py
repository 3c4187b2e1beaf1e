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
