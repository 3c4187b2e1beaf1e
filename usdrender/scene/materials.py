"""UsdShade material bindings to UsdPreviewSurface inputs: constants, and textures for the
inputs both the G-buffer and the forward pass evaluate per pixel."""

from __future__ import annotations

from collections import Counter
from dataclasses import fields, replace

from pxr import Usd, UsdGeom, UsdShade

from usdrender import log
from usdrender.errors import InputError
from usdrender.scene.materialx.material import is_materialx_surface, read_materialx
from usdrender.scene.texture_files import TextureFiles
from usdrender.scene.textures import CHANNELS, TextureRef, input_value, texture_for
from usdrender.scene.types import FALLBACK_DISPLAY_COLOR, Material, PrimvarSource
from usdrender.scene.validate import finite_material_values

# UsdPreviewSurface input name -> Material field
_INPUTS = {
    "diffuseColor": "diffuse_color",
    "emissiveColor": "emissive_color",
    "useSpecularWorkflow": "use_specular_workflow",
    "specularColor": "specular_color",
    "metallic": "metallic",
    "roughness": "roughness",
    "clearcoat": "clearcoat",
    "clearcoatRoughness": "clearcoat_roughness",
    "opacity": "opacity",
    "opacityThreshold": "opacity_threshold",
    "ior": "ior",
    "occlusion": "occlusion",
}
# Textured per pixel in both paths; the G-buffer keeps these per pixel (see shaders/common/).
TEXTURED_INPUTS = ("diffuseColor", "metallic", "roughness", "normal", "opacity", "emissiveColor",
                   "occlusion", "specularColor", "ior", "clearcoat", "clearcoatRoughness")
# Textured inputs the 20-byte G-buffer cannot hold: a scene with any adds three targets.
EXTENDED_INPUTS = ("emissiveColor", "occlusion", "specularColor", "ior", "clearcoat",
                   "clearcoatRoughness")
_FIELD_TYPES = {f.name: f.type for f in fields(Material)}


def _coerce(field: str, value):
    kind = _FIELD_TYPES[field]
    if "tuple" in str(kind):
        return tuple(float(c) for c in value)[:3]
    if "bool" in str(kind):
        return bool(int(value))
    return float(value)


def _fallback_value(ref: TextureRef, field: str):
    """What a texture without an image yields for ``field``: its fallback, channel-selected
    (a single channel on a colour input fills all three)."""
    value = ref.fallback_value()
    colour = "tuple" in str(_FIELD_TYPES[field])
    if isinstance(value, tuple):
        return value if colour else _coerce(field, value[0])
    return (value, value, value) if colour else _coerce(field, value)


def _primvar_reader(inp: UsdShade.Input, time: Usd.TimeCode):
    """(reader id, varname, fallback) when a UsdPrimvarReader_* drives the input."""
    for attr in inp.GetValueProducingAttributes(shaderOutputsOnly=True):
        shader = UsdShade.Shader(attr.GetPrim())
        shader_id = str(shader.GetIdAttr().Get() or "")
        if not shader_id.startswith("UsdPrimvarReader_"):
            return None
        value = input_value(shader.GetInput("varname"), time, "")
        fb = input_value(shader.GetInput("fallback"), time, 0.0)  # the readers' default is 0
        fb = tuple(float(c) for c in fb) if hasattr(fb, "__len__") else (float(fb),)
        return shader_id, str(value or ""), fb
    return None


# What a UsdPrimvarReader may drive, by the channel of the vertex colour that carries its
# primvar: float3 (or float4's rgb) readers on colour inputs the rgb, float readers on float
# inputs the a. Input i is bit 1 << i of the material's feeds (PV_* in shaders/common/surface.glsl).
RGB_PRIMVAR_INPUTS = ("diffuseColor", "emissiveColor", "specularColor")
A_PRIMVAR_INPUTS = ("opacity", "roughness", "metallic", "clearcoat", "clearcoatRoughness", "ior",
                    "occlusion")
# (normal, point and vector are float3 underneath, the specification says)
_READER_CHANNEL = {"UsdPrimvarReader_float": "a", "UsdPrimvarReader_float3": "rgb",
                   "UsdPrimvarReader_float4": "rgb", "UsdPrimvarReader_normal": "rgb",
                   "UsdPrimvarReader_point": "rgb", "UsdPrimvarReader_vector": "rgb"}


def feed_bits(inputs: tuple[str, ...], names: tuple[str, ...]) -> int:
    return sum(1 << names.index(name) for name in inputs)


def _assign_readers(path: str, readers: list[tuple[str, str, str, tuple]]):
    """The primvars the vertex colour carries and the inputs they feed. Per channel the first
    reader's (primvar, fallback), in UsdPreviewSurface input order, wins and every reader of the
    same pair shares it; the others keep their fallback (already their input's constant), with
    one warning per material."""
    chosen: dict[str, tuple[str, tuple]] = {}
    fed: dict[str, list[tuple[str, str]]] = {"rgb": [], "a": []}  # (input, primvar)
    left: dict[str, list[tuple[str, str]]] = {"rgb": [], "a": []}
    for name, channel, varname, fallback in readers:
        pair = chosen.setdefault(channel, (varname, fallback))
        (fed if pair == (varname, fallback) else left)[channel].append((name, varname))

    def listed(entries: list[tuple[str, str]]) -> str:
        return ", ".join(f"{name} ({varname!r})" for name, varname in entries)

    for channel, kind in (("rgb", "float3"), ("a", "float")):
        if left[channel]:
            log.warn(f"{path}: one UsdPrimvarReader_{kind} primvar (and fallback) per material "
                     f"reaches the vertex data, read by {listed(fed[channel])}; reader fallback "
                     f"used for {listed(left[channel])}")
    rgb, a = chosen.get("rgb"), chosen.get("a")
    source = PrimvarSource(rgb=rgb[0] if rgb else None, rgb_fallback=rgb[1] if rgb else (1.0,) * 3,
                           a=a[0] if a else None, a_fallback=a[1][0] if a else 1.0)
    return source, tuple(n for n, _ in fed["rgb"]), tuple(n for n, _ in fed["a"])


# --material-purpose: the binding purpose asked for, as Storm asks for "preview" and final-frame
# renderers (Karma, RenderMan) for "full"; UsdShade falls back to all-purpose bindings for both.
MATERIAL_PURPOSES = {"preview": UsdShade.Tokens.preview, "full": UsdShade.Tokens.full,
                     "all": UsdShade.Tokens.allPurpose}
DEFAULT_MATERIAL_PURPOSE = "preview"


def purpose_token(name: str) -> str:
    if name not in MATERIAL_PURPOSES:
        raise InputError(f"--material-purpose {name}: expected one of {', '.join(MATERIAL_PURPOSES)}")
    return MATERIAL_PURPOSES[name]


def binding_rule(rel: Usd.Relationship) -> str:
    """How a material was bound, from the binding relationship UsdShade chose: direct or
    collection (with its path), the binding's purpose and its bindMaterialAs strength."""
    parts = rel.GetName().split(":")[2:]  # after material:binding
    collection = bool(parts) and parts[0] == "collection"
    if collection:
        parts = parts[1:]
    purpose = parts[0] if parts and parts[0] in (UsdShade.Tokens.preview, UsdShade.Tokens.full) \
        and (not collection or len(parts) > 1) else "all"
    strength = UsdShade.MaterialBindingAPI.GetMaterialBindingStrength(rel)
    if collection:
        path = UsdShade.MaterialBindingAPI.CollectionBinding(rel).GetCollectionPath()
        return f"collection {path} ({purpose} purpose, {strength})"
    return f"direct on {rel.GetPrim().GetPath()} ({purpose} purpose, {strength})"


class MaterialTable:
    """Reads each bound material once; index 0 is the displayColor fallback. ``purpose`` is a
    key of MATERIAL_PURPOSES."""

    def __init__(self, time: Usd.TimeCode, files: TextureFiles | None = None,
                 purpose: str = DEFAULT_MATERIAL_PURPOSE):
        self.time = time
        self.files = files or TextureFiles()
        self.purpose = purpose_token(purpose)
        # material index -> binding rule -> prims bound by it (usdrender info)
        self.rules: dict[int, Counter] = {}
        self.materials: list[Material] = [Material(
            path="<displayColor>", diffuse_color=FALLBACK_DISPLAY_COLOR, rgb_inputs=("diffuseColor",),
            primvars=PrimvarSource(rgb="displayColor", rgb_fallback=FALLBACK_DISPLAY_COLOR))]
        self._index: dict[str, int] = {}
        self._display_opacity: int | None = None

    def indices_for(self, prims: list[Usd.Prim]) -> list[int | None]:
        """Material indices bound to ``prims`` for the table's purpose, resolved in one batched
        UsdShade call (direct and collection bindings, bindMaterialAs strength, the purpose's
        bindings falling back to all-purpose ones); None where nothing usable is bound."""
        if not prims:
            return []
        materials, rels = UsdShade.MaterialBindingAPI.ComputeBoundMaterials(prims, self.purpose)
        out: list[int | None] = []
        for material, rel in zip(materials, rels, strict=True):
            index = self._material_index(material) if material else None
            if index is not None:
                self.rules.setdefault(index, Counter())[binding_rule(rel)] += 1
            out.append(index)
        return out

    def _material_index(self, material: UsdShade.Material) -> int | None:
        key = str(material.GetPath())
        if key not in self._index:
            read = self._read(material)
            if read is None:
                self._index[key] = -1
            else:
                self.materials.append(read)
                self._index[key] = len(self.materials) - 1
        found = self._index[key]
        return None if found < 0 else found

    def checked_space(self, path: str, ref: TextureRef) -> TextureRef:
        """``ref`` with a colour space the OCIO config knows; an unknown one is warned about
        (naming the material and the file) and replaced by auto."""
        if self.files.colour.known(ref.color_space):
            return ref
        log.warn(f"{path}: texture {ref.authored} has colour space {ref.color_space!r}, which the "
                 "OCIO config does not know; read as auto (sRGB for 8-bit colour images)", True)
        return replace(ref, color_space="auto")

    def finish(self) -> None:
        """Record on each material the binding rules that bound it and how many prims each."""
        for index, rules in self.rules.items():
            self.materials[index].bindings = dict(rules.most_common())

    def unbound_index_for(self, prim: Usd.Prim, inherited=None, names=None) -> int | None:
        """Material of a prim without a usable material: Storm's fallback surface shows
        displayColor and displayOpacity, and a prim with a displayOpacity primvar is translucent
        there (HdStGetMaterialTag), so it gets a fallback material whose opacity reads it; None
        (index 0, opaque displayColor) for the others. ``inherited``: a function giving the
        constant primvars the prim inherits (a displayOpacity on an ancestor counts); ``names``:
        the prim's authored property names where the caller has them."""
        own = names is None or "primvars:displayOpacity" in names
        pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar("displayOpacity") if own else None
        if not (pv and pv.HasAuthoredValue()) and "displayOpacity" not in (
                inherited() if inherited else {}):
            return None
        if self._display_opacity is None:
            self.materials.append(Material(
                path="<displayColor, displayOpacity>", diffuse_color=FALLBACK_DISPLAY_COLOR,
                rgb_inputs=("diffuseColor",), a_inputs=("opacity",),
                primvars=PrimvarSource(rgb="displayColor", rgb_fallback=FALLBACK_DISPLAY_COLOR,
                                       a="displayOpacity", a_fallback=1.0)))
            self._display_opacity = len(self.materials) - 1
        return self._display_opacity

    def uv_primvar_for(self, index: int | None) -> str:
        return "st" if index is None else self.materials[index].uv_primvar

    def color_source_for(self, index: int | None) -> PrimvarSource:
        """The primvars a mesh's vertex colour carries for its material (None: index 0)."""
        return self.materials[0 if index is None else index].primvars

    def _read(self, material: UsdShade.Material) -> Material | None:
        path = str(material.GetPath())
        # Storm's render contexts: a MaterialX surface (outputs:mtlx:surface) wins over the
        # universal one, which is the fallback where the MaterialX network cannot be read
        shader = material.ComputeSurfaceSource("mtlx")[0]
        if shader and is_materialx_surface(shader):
            read = read_materialx(self, path, shader)
            if read is not None:
                return read
            shader = material.ComputeSurfaceSource()[0]
            if not shader or shader.GetIdAttr().Get() != "UsdPreviewSurface":
                return None  # read_materialx warned, naming the fallback
        if not shader:
            log.warn(f"{path}: material has no surface shader; displayColor used")
            return None
        shader_id = shader.GetIdAttr().Get()
        if shader_id != "UsdPreviewSurface":
            log.warn(f"{path}: surface shader {shader_id!r} is not UsdPreviewSurface; "
                     "displayColor used")
            return None
        values: dict = {}
        textures: dict[str, TextureRef] = {}
        readers: list[tuple[str, str, str, tuple]] = []  # input, channel, varname, fallback
        for name in list(_INPUTS) + ["normal"]:
            inp = shader.GetInput(name)
            if not inp:
                continue
            producers = inp.GetValueProducingAttributes()
            if inp.HasConnectedSource() and not producers:
                log.warn(f"{path}: input {name} has a connection cycle or a dangling "
                         "connection; material skipped, displayColor used", True)
                return None
            field = _INPUTS.get(name)
            ref = texture_for(inp, self.time)
            if ref is not None and not ref.file:
                # no file is no fault: the specification makes the fallback the value
                log.detail(f"{path}: the UsdUVTexture on {name} names no file; its fallback "
                           f"{ref.fallback} ({ref.channel}) is the value")
                if field:
                    values[field] = _fallback_value(ref, field)
                continue
            if ref is not None:
                image = self.files.get(ref.file)
                if isinstance(image, str):
                    log.warn(f"{path}: texture {ref.authored} for {name}: {image}; its fallback "
                             "is used", True)
                    if field:
                        values[field] = _fallback_value(ref, field)
                    continue
                if name in TEXTURED_INPUTS:
                    textures[name] = self.checked_space(path, ref)
                    continue
                log.warn(f"{path}: a texture on {name} is not supported yet; its fallback is used")
                if field:
                    values[field] = _fallback_value(ref, field)
                continue
            if field is None:
                continue
            reader = _primvar_reader(inp, self.time)
            if reader is not None:
                shader_id, varname, fallback = reader
                channel = _READER_CHANNEL.get(shader_id)
                wanted = "rgb" if name in RGB_PRIMVAR_INPUTS else "a" if name in A_PRIMVAR_INPUTS \
                    else None
                if channel is None or channel != wanted or not fallback:
                    log.warn(f"{path}: input {name} reads primvar {varname!r} through {shader_id}, "
                             "which usdrender does not evaluate there; the input's fallback is used")
                    continue
                # a scalar (the unauthored 0) stands for all three components
                fallback = (fallback * 3)[:3] if channel == "rgb" else fallback[:1]
                # Storm shows the reader's fallback, not the input's value, where the primvar is
                # missing; the constant holds it for meshes whose vertex colour lacks the primvar
                values[field] = _coerce(field, fallback if channel == "rgb" else fallback[0])
                if varname:  # an empty varname reads nothing: the fallback everywhere
                    readers.append((name, channel, varname, fallback))
                continue
            if producers and not UsdShade.Input.IsInput(producers[0]):
                shader_id = UsdShade.Shader(producers[0].GetPrim()).GetIdAttr().Get()
                log.warn(f"{path}: input {name} is connected to {shader_id!r}, which usdrender "
                         "does not evaluate; its fallback is used")
                continue
            value = None
            for attr in producers:
                if UsdShade.Input.IsInput(attr):
                    value = attr.Get(self.time)
                    break
            else:
                if not producers or not inp.HasConnectedSource():
                    value = inp.Get(self.time)
            if value is None:
                continue
            values[field] = _coerce(field, value)
        values, textures = finite_material_values(path, values, textures)
        uv = next((t.uv_primvar for t in textures.values()), "st")
        source, rgb_inputs, a_inputs = _assign_readers(path, readers)
        return Material(path=path, textures=textures, uv_primvar=uv, primvars=source,
                        rgb_inputs=rgb_inputs, a_inputs=a_inputs, **values)


__all__ = ["A_PRIMVAR_INPUTS", "CHANNELS", "DEFAULT_MATERIAL_PURPOSE", "MATERIAL_PURPOSES",
           "MaterialTable", "RGB_PRIMVAR_INPUTS", "TEXTURED_INPUTS"]
