"""A MaterialX material as a Material: constants from the folded surface mapping, and a
MaterialGraph (GLSL, parameters, images) for the inputs its pattern graph drives per pixel."""

from __future__ import annotations

from usdrender import log
from usdrender.scene.materialx.graph import GraphError, field_code, is_materialx_surface, translate_surface
from usdrender.scene.materialx.values import FileValue, Unsupported
from usdrender.scene.textures import TextureRef
from usdrender.scene.types import Material, MaterialGraph, PrimvarSource


def _fallback_name(shader) -> str:
    """What a material whose MaterialX network fails is drawn with."""
    from pxr import UsdShade

    material = UsdShade.Material(shader.GetPrim().GetParent())
    while material.GetPrim() and not material:
        material = UsdShade.Material(material.GetPrim().GetParent())
    universal = material.ComputeSurfaceSource()[0] if material else None
    if universal and universal.GetIdAttr().Get() == "UsdPreviewSurface":
        return "its UsdPreviewSurface is used"
    return "displayColor used"


def read_materialx(table, path: str, shader) -> Material | None:
    """``table``: the MaterialTable (texture files, time, colour-space checks). None, with one
    warning naming the material (bad input: --strict fails), when the network cannot be read."""
    def check_file(file: FileValue, node: str) -> bool:
        image = table.files.get(file.path)
        if isinstance(image, str):
            log.warn(f"{path}: texture {file.authored} of {node}: {image}; its default is used", True)
            return True
        return False

    try:
        fields, builder = translate_surface(shader, path, table.time, log.warn, check_file)
        constants, lines, driven = field_code(builder, fields)
    except (GraphError, Unsupported) as exc:
        log.warn(f"{path}: MaterialX network cannot be read ({exc}); {_fallback_name(shader)}", True)
        return None
    source = _primvar_source(path, builder.readers)
    uv = _uv_primvar(path, builder.uv_names)
    refs = []
    for image in builder.images:
        space = (image.file.color_space or "auto") if image.colour else "raw"
        ref = TextureRef(file=image.file.path, authored=image.file.authored, channel="graph",
                         fallback=image.default, wrap_s=image.wrap_s, wrap_t=image.wrap_t,
                         color_space=space, uv_primvar=uv)
        refs.append(table.checked_space(path, ref))
    graph = None
    if lines:
        graph = MaterialGraph(code="\n".join(builder.lines + lines), params=tuple(builder.params),
                              images=tuple(refs), image_colour=tuple(i.colour for i in builder.images),
                              fields=driven)
    return Material(path=path, uv_primvar=uv, primvars=source, graph=graph, **constants)


def _primvar_source(path: str, readers: list) -> PrimvarSource:
    owned = {ch: (name, fb) for _, ch, name, fb in readers if ch in ("rgb", "a")}
    lost = [(label, name) for label, ch, name, _ in readers if ch.endswith("-lost")]
    if lost:
        log.warn(f"{path}: one float3 and one float primvar per material reach the vertex data; "
                 + ", ".join(f"{label} ({name!r})" for label, name in lost) + " read their defaults")
    rgb, a = owned.get("rgb"), owned.get("a")
    return PrimvarSource(rgb=rgb[0] if rgb else None, rgb_fallback=tuple(rgb[1]) if rgb else (1.0,) * 3,
                         a=a[0] if a else None, a_fallback=a[1][0] if a else 1.0)


def _uv_primvar(path: str, names: list[str]) -> str:
    """The material's one UV set: MaterialX texcoord index 0 is Storm's ``st``; a vector2
    geompropvalue names another."""
    others = list(dict.fromkeys(n for n in names if n != "st"))
    if len(others) > 1 or (others and "st" in names):
        log.warn(f"{path}: the material reads UV sets {', '.join(dict.fromkeys(names))}; one UV set "
                 f"per material reaches the vertex data, {others[0]!r} is used")
    return others[0] if others else "st"


__all__ = ["is_materialx_surface", "read_materialx"]
