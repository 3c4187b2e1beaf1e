"""UsdUVTexture networks behind UsdPreviewSurface inputs, reduced to texture references:
file, channel, scale/bias/fallback, wraps, colour space, UV primvar and UsdTransform2d."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Usd, UsdShade

CHANNELS = ("r", "g", "b", "a", "rgb")
# UsdUVTexture's fallback (the UsdPreviewSurface specification): the value of every output,
# per channel, where no image is read; a float3 fallback (as authored in OpenUSD's own tests)
# keeps the default's alpha
DEFAULT_FALLBACK = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class TextureRef:
    file: str  # resolved path; may hold <UDIM>, or an Ar package path like a.usdz[tex.png];
    #            "" where the UsdUVTexture names no file (its fallback is the value)
    authored: str  # as written in the stage, for messages
    channel: str  # r, g, b, a or rgb
    scale: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    bias: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    fallback: tuple[float, float, float, float] = DEFAULT_FALLBACK
    wrap_s: str = "useMetadata"
    wrap_t: str = "useMetadata"
    color_space: str = "auto"  # raw, sRGB, auto or an OCIO colour space (texture_colour.py)
    uv_primvar: str = "st"
    uv_transform: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)  # 2x3, row-major

    def fallback_value(self) -> float | tuple[float, float, float]:
        """The output's value where no image is read: the fallback's channel, or its rgb."""
        if self.channel == "rgb":
            return tuple(self.fallback[:3])
        return self.fallback[CHANNELS.index(self.channel)]

    def transform_matrix(self) -> np.ndarray:
        m = np.eye(3)
        m[:2] = np.reshape(self.uv_transform, (2, 3))
        return m


def input_value(inp: UsdShade.Input | None, time: Usd.TimeCode, default=None):
    """An input's value through Material interface connections; ``default`` if unauthored."""
    if not inp:
        return default
    for attr in inp.GetValueProducingAttributes():
        if UsdShade.Input.IsInput(attr):
            value = attr.Get(time)
            if value is not None:
                return value
    value = inp.Get(time)
    return default if value is None else value


def _source_output(inp: UsdShade.Input):
    """(shader, output name) that drives this input, or None."""
    for attr in inp.GetValueProducingAttributes(shaderOutputsOnly=True):
        return UsdShade.Shader(attr.GetPrim()), attr.GetBaseName()
    return None


def asset_color_space(inp: UsdShade.Input) -> str:
    """The ``colorSpace`` metadata of the attribute that holds an asset input's value (the
    input itself or the Material interface input it reads), '' when none is authored."""
    for attr in inp.GetValueProducingAttributes() or [inp.GetAttr()]:
        if UsdShade.Input.IsInput(attr) and attr.HasColorSpace():
            return str(attr.GetColorSpace())
    attr = inp.GetAttr()
    return str(attr.GetColorSpace()) if attr.HasColorSpace() else ""


def texture_color_space(shader: UsdShade.Shader, time: Usd.TimeCode) -> str:
    """UsdUVTexture: an explicit sourceColorSpace raw or sRGB wins; under auto (authored or
    not) the file's colorSpace metadata, else auto."""
    token = str(input_value(shader.GetInput("sourceColorSpace"), time, "auto"))
    if token != "auto":
        return token
    file_input = shader.GetInput("file")
    return (asset_color_space(file_input) if file_input else "") or "auto"


def anchored_path(value: Sdf.AssetPath, attrs, time: Usd.TimeCode) -> str:
    """The resolved path of an asset value, else the authored one anchored to the layer that
    authored it (one of ``attrs``): UDIM paths do not resolve as a whole, and a missing file
    must be reported missing, not read from the process's working folder (or, inside a
    .usdz, from beside the package)."""
    if value.resolvedPath:
        return value.resolvedPath
    for attr in attrs:
        stack = attr.GetPropertyStack(time) if attr else None
        if stack:
            return Sdf.ComputeAssetPathRelativeToLayer(stack[0].layer, value.path)
    return value.path


def _resolve_asset(inp: UsdShade.Input, time: Usd.TimeCode) -> tuple[str, str] | None:
    value = input_value(inp, time)
    if not isinstance(value, Sdf.AssetPath) or not value.path:
        return None
    attrs = inp.GetValueProducingAttributes() or [inp.GetAttr()]
    return anchored_path(value, attrs, time), value.path  # unresolved: loading reports it


def _uv_source(texture: UsdShade.Shader, time: Usd.TimeCode) -> tuple[str, tuple[float, ...]]:
    """UV primvar name and the UsdTransform2d between it and the texture (in*scale*rot+t)."""
    transform = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    st = texture.GetInput("st")
    source = _source_output(st) if st else None
    if source is not None and source[0].GetIdAttr().Get() == "UsdTransform2d":
        node = source[0]
        sx, sy = input_value(node.GetInput("scale"), time, (1.0, 1.0))
        rot = math.radians(float(input_value(node.GetInput("rotation"), time, 0.0)))
        tx, ty = input_value(node.GetInput("translation"), time, (0.0, 0.0))
        c, s = math.cos(rot), math.sin(rot)
        # out = R(rot) * (S * in) + t, rotation counter-clockwise in degrees
        transform = (c * sx, -s * sy, tx, s * sx, c * sy, ty)
        source = _source_output(node.GetInput("in")) if node.GetInput("in") else None
    name = "st"
    if source is not None and str(source[0].GetIdAttr().Get()).startswith("UsdPrimvarReader"):
        name = str(input_value(source[0].GetInput("varname"), time, "st"))
    return name, transform


def padded4(value, default: tuple[float, ...]) -> tuple[float, float, float, float]:
    """A float4 input's value; a scalar or a shorter vector (a float3 fallback) keeps the
    default's remaining components."""
    given = [float(v) for v in value] if hasattr(value, "__len__") else [float(value)]
    return tuple(given[:4] + list(default[len(given):4]))


def texture_for(inp: UsdShade.Input, time: Usd.TimeCode) -> TextureRef | None:
    """The texture reference driving a UsdPreviewSurface input, if any; a UsdUVTexture that
    names no file (unauthored or empty) gives a reference whose ``file`` is ""."""
    source = _source_output(inp)
    if source is None:
        return None
    shader, output = source
    if shader.GetIdAttr().Get() != "UsdUVTexture" or output not in CHANNELS:
        return None
    asset = _resolve_asset(shader.GetInput("file"), time) if shader.GetInput("file") else None
    asset = asset or ("", "")
    uv_primvar, uv_transform = _uv_source(shader, time)

    def vec4(name, default):
        return padded4(input_value(shader.GetInput(name), time, default), default)

    return TextureRef(
        file=asset[0], authored=asset[1], channel=output,
        scale=vec4("scale", (1, 1, 1, 1)), bias=vec4("bias", (0, 0, 0, 0)),
        fallback=vec4("fallback", DEFAULT_FALLBACK),
        wrap_s=str(input_value(shader.GetInput("wrapS"), time, "useMetadata")),
        wrap_t=str(input_value(shader.GetInput("wrapT"), time, "useMetadata")),
        color_space=texture_color_space(shader, time),
        uv_primvar=uv_primvar, uv_transform=uv_transform,
    )
