"""The MaterialX nodes usdrender evaluates itself, each as a GLSL expression and, where every
input is constant, as a numpy constant (folded before any GLSL is written). Nodes the MaterialX
library defines as node graphs (place2d, tiledimage, separate3, UsdUVTexture, range, ...) are not
here: usdrender/scene/materialx/graph.py inlines their graphs, made of these."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from usdrender.scene.materialx.values import (
    GLSL_TYPES,
    SIZES,
    Builder,
    FileValue,
    Image,
    Unsupported,
    Value,
    const,
    convert,
)


@dataclass
class Call:
    """One node being evaluated: its inputs (already Values), output type and name."""

    b: Builder
    node: str  # for messages: the node's path or name
    category: str
    out_type: str
    output: str
    args: dict[str, Value]

    def arg(self, name: str, type_: str | None = None) -> Value:
        v = self.args.get(name)
        if v is None:
            raise Unsupported(self.node, f"input {name} has no value")
        return convert(v, type_, self.b) if type_ else v


def _np(v: Value):
    return np.asarray(v.const, dtype=np.float64) if v.type in SIZES else v.const


def _fold_or_emit(call: Call, names: tuple[str, ...], fold: Callable, glsl: Callable,
                  types: tuple[str | None, ...] | None = None) -> Value:
    """Evaluate with numpy when every input is constant, else emit GLSL; inputs converted to
    ``types`` (None: as they are) first."""
    vals = [call.arg(n, (types or (None,) * len(names))[i]) for i, n in enumerate(names)]
    if all(not v.dynamic for v in vals):
        return const(call.out_type, fold(*[_np(v) for v in vals]))
    return call.b.emit(call.out_type, glsl(*[call.b.glsl(v) for v in vals]))


def _binary(op: str, fold: Callable):
    def impl(call: Call) -> Value:
        return _fold_or_emit(call, ("in1", "in2"), fold, lambda a, b: f"({a} {op} {b})")
    return impl


def _func(name: str, fold: Callable, inputs: tuple[str, ...] = ("in",), same_type: bool = False):
    """A GLSL built-in ``name`` over ``inputs``; ``same_type``: every input converted to the
    output type first (pow, atan need matching argument types)."""
    def impl(call: Call) -> Value:
        types = (call.out_type,) * len(inputs) if same_type else None
        return _fold_or_emit(call, inputs, fold, lambda *a: f"{name}({', '.join(a)})", types)
    return impl


def _mix(call: Call) -> Value:
    return _fold_or_emit(call, ("fg", "bg", "mix"), lambda fg, bg, m: bg + (fg - bg) * m,
                         lambda fg, bg, m: f"mix({bg}, {fg}, {m})")


def _clamp(call: Call) -> Value:
    return _fold_or_emit(call, ("in", "low", "high"), lambda x, lo, hi: np.minimum(np.maximum(x, lo), hi),
                         lambda x, lo, hi: f"clamp({x}, {lo}, {hi})")


def _remap(call: Call) -> Value:
    names = ("in", "inlow", "inhigh", "outlow", "outhigh")
    return _fold_or_emit(
        call, names, lambda x, a, b, c, d: c + (x - a) * (d - c) / (b - a),
        lambda x, a, b, c, d: f"({c} + ({x} - {a}) * ({d} - {c}) / ({b} - {a}))")


def _smoothstep(call: Call) -> Value:
    def fold(x, lo, hi):
        t = np.clip((x - lo) / np.where(hi == lo, 1e-30, hi - lo), 0.0, 1.0)
        return t * t * (3 - 2 * t)
    return _fold_or_emit(call, ("in", "low", "high"), fold, lambda x, lo, hi: f"smoothstep({lo}, {hi}, {x})")


def _invert(call: Call) -> Value:
    return _fold_or_emit(call, ("amount", "in"), lambda a, x: a - x, lambda a, x: f"({a} - {x})")


def _luminance(call: Call) -> Value:
    rgb = call.arg("in")
    coeffs = call.arg("lumacoeffs", "color3")
    if not rgb.dynamic and not coeffs.dynamic:
        c = _np(rgb)
        y = float(np.dot(c[:3], _np(coeffs)))
        return const(call.out_type, [y, y, y] + ([c[3]] if c.size == 4 else []))
    e, k = call.b.glsl(rgb), call.b.glsl(coeffs)
    y = f"dot(({e}).rgb, {k})"
    return call.b.emit(call.out_type, f"vec4(vec3({y}), ({e}).a)" if call.out_type == "color4"
                       else f"vec3({y})")


def _dot_product(call: Call) -> Value:
    return _fold_or_emit(call, ("in1", "in2"), lambda a, b: float(np.dot(a, b)),
                         lambda a, b: f"dot({a}, {b})")


def _cross(call: Call) -> Value:
    return _fold_or_emit(call, ("in1", "in2"), np.cross, lambda a, b: f"cross({a}, {b})")


def _magnitude(call: Call) -> Value:
    return _fold_or_emit(call, ("in",), lambda a: float(np.linalg.norm(a)), lambda a: f"length({a})")


def _normalize(call: Call) -> Value:
    return _fold_or_emit(call, ("in",), lambda a: a / max(np.linalg.norm(a), 1e-30),
                         lambda a: f"normalize({a})")


def _conditional(op: str, fold: Callable):
    def impl(call: Call) -> Value:
        v1, v2 = call.arg("value1"), call.arg("value2")
        if not (v1.dynamic or v2.dynamic):  # a constant condition picks its branch
            return convert(call.arg("in1" if fold(_np(v1), _np(v2)) else "in2"), call.out_type, call.b)
        types = (None, None, call.out_type, call.out_type)
        return _fold_or_emit(call, ("value1", "value2", "in1", "in2"),
                             lambda v1, v2, a, b: a if fold(v1, v2) else b,
                             lambda v1, v2, a, b: f"(({v1}) {op} ({v2}) ? {a} : {b})", types)
    return impl


def _passthrough(name: str):
    def impl(call: Call) -> Value:
        return convert(call.arg(name), call.out_type, call.b)
    return impl


def _extract(call: Call) -> Value:
    v, index = call.arg("in"), call.arg("index")
    if index.dynamic:
        raise Unsupported(call.node, "a connected extract index is not evaluated")
    i = int(index.const)
    if not v.dynamic:
        return const("float", _np(v)[i])
    return call.b.emit("float", f"({v.expr})[{i}]")


def _combine(count: int):
    def impl(call: Call) -> Value:
        vals = [call.arg(f"in{i + 1}") for i in range(count)]
        if all(not v.dynamic for v in vals):
            return const(call.out_type, np.concatenate([np.atleast_1d(_np(v)) for v in vals]))
        return call.b.emit(call.out_type, f"{GLSL_TYPES[call.out_type]}("
                           f"{', '.join(call.b.glsl(v) for v in vals)})")
    return impl


_SWIZZLE = {"r": 0, "g": 1, "b": 2, "a": 3, "x": 0, "y": 1, "z": 2, "w": 3}


def _swizzle(call: Call) -> Value:
    """MaterialX 1.38 swizzle (1.39 documents are upgraded to extract/combine on read)."""
    v, channels = call.arg("in"), call.arg("channels")
    letters = str(channels.const or "")
    if len(letters) != SIZES.get(call.out_type, -1):
        raise Unsupported(call.node, f"swizzle channels {letters!r} do not make a {call.out_type}")
    if not v.dynamic:
        src = np.atleast_1d(_np(v))
        return const(call.out_type, [float(c) if c in "01" else src[_SWIZZLE[c]] for c in letters])
    e = v.expr if SIZES[v.type] > 1 else f"vec4({v.expr})"
    parts = [c if c in "01" else f"({e}).{'xyzw'[_SWIZZLE[c]]}" for c in letters]
    parts = [f"{p}.0" if p in "01" else p for p in parts]
    return call.b.emit(call.out_type, parts[0] if len(parts) == 1 else
                       f"{GLSL_TYPES[call.out_type]}({', '.join(parts)})")


def _rotate2d(call: Call) -> Value:
    """Clockwise by ``amount`` degrees (MaterialX's rotate2d)."""
    def fold(v, amount):
        a = np.radians(amount)
        return np.array([np.cos(a) * v[0] + np.sin(a) * v[1], -np.sin(a) * v[0] + np.cos(a) * v[1]])
    return _fold_or_emit(call, ("in", "amount"), fold,
                         lambda v, a: f"(mat2(cos(radians({a})), -sin(radians({a})), sin(radians({a})), "
                                      f"cos(radians({a}))) * {v})")


# Geometry: the fragment's texcoord (the material's UV primvar), world position and normal.
def _texcoord(call: Call) -> Value:
    index = call.arg("index")
    if index.dynamic or int(index.const) != 0:
        raise Unsupported(call.node, "texcoord index other than 0 (one UV set per material)")
    call.b.uv_names.append("st")
    return convert(Value("vector2", expr="st"), call.out_type, call.b)


def _position(call: Call) -> Value:
    return Value(call.out_type, expr="P")  # world space; the ``space`` input is not evaluated


def _normal(call: Call) -> Value:
    return Value(call.out_type, expr="N")


def _geompropvalue(call: Call) -> Value:
    """A primvar: vector2 ones are the material's UV set, float ones ride on the vertex
    primvar's a, colours and vectors on its rgb (as UsdPrimvarReader inputs do)."""
    name = str(call.arg("geomprop").const or "")
    default = call.arg("default")
    if default.dynamic:
        raise Unsupported(call.node, "a connected geompropvalue default is not evaluated")
    if call.out_type == "vector2":
        call.b.uv_names.append(name)
        return Value("vector2", expr="st")
    if call.out_type in ("float", "integer"):
        fallback = default.floats()[:1]
        if not call.b.reader(call.node, "a", name, fallback):
            return const(call.out_type, fallback)
        return call.b.emit("float", f"((primvar_valid & PRIMVAR_A) != 0u ? primvar.a : "
                                    f"{call.b.glsl(const('float', fallback))})")
    if SIZES.get(call.out_type, 0) >= 3:
        fallback = default.floats()[:3]
        if not call.b.reader(call.node, "rgb", name, fallback):
            return convert(const("color3", fallback), call.out_type)
        rgb = call.b.emit("color3", f"((primvar_valid & PRIMVAR_RGB) != 0u ? primvar.rgb : "
                                    f"{call.b.glsl(const('color3', fallback))})")
        if call.out_type != "color4":
            return convert(rgb, call.out_type, call.b)
        alpha = call.b.glsl(const("float", default.floats()[3:4] or (1.0,)))
        return call.b.emit("color4", f"vec4({rgb.expr}, {alpha})")
    raise Unsupported(call.node, f"geompropvalue of type {call.out_type}")


_ADDRESS = {"periodic": "repeat", "clamp": "clamp", "mirror": "mirror", "constant": "clamp"}
_IMAGE_SWIZZLE = {"float": ".r", "vector2": ".rg", "vector3": ".rgb", "color3": ".rgb",
                  "vector4": "", "color4": ""}
MAX_IMAGES = 11  # the u_tex[] slots (TEXTURED_INPUTS) a material's draws bind


def _image(call: Call) -> Value:
    """A texture read: the file's texel at the texcoord input, the default outside [0, 1] for
    'constant' address modes and where the file cannot be read (images are checked later,
    see graph.read_graph_material)."""
    file = call.arg("file").const
    default = convert(call.arg("default"), call.out_type, call.b)
    if not isinstance(file, FileValue) or not file.path:
        return default
    if call.b.check_file is not None and call.b.check_file(file, call.node):
        return default  # the evaluator warned: the file cannot be read
    if default.dynamic:
        raise Unsupported(call.node, "a connected image default is not evaluated")
    modes = [str(call.arg(m).const or "periodic") for m in ("uaddressmode", "vaddressmode")]
    b = call.b
    if len(b.images) >= MAX_IMAGES:
        raise Unsupported(call.node, f"more than {MAX_IMAGES} images in one material")
    dflt = tuple(default.floats()) + (0.0,) * (4 - SIZES[call.out_type])
    slot = len(b.images)
    b.images.append(Image(file, dflt[:4], _ADDRESS.get(modes[0], "repeat"), _ADDRESS.get(modes[1], "repeat"),
                          call.out_type in ("color3", "color4"), slot))
    uv = b.glsl(convert(call.arg("texcoord"), "vector2", b))
    if "<UDIM>" in file.path:
        texel = b.emit("vector4", f"texture_input({slot}, {uv})")  # the UDIM tile lookup
    else:
        # a plain texture read with a literal sampler (the sampler repeats or clamps; mirror is
        # folded here): cheaper than texture_input's general path, on llvmpipe by half
        folded = [f"mirror_wrap({uv}.{axis})" if mode == "mirror" else f"{uv}.{axis}"
                  for axis, mode in zip("xy", modes, strict=True)]
        coords = uv if "mirror" not in modes else f"vec2({', '.join(folded)})"
        texel = b.emit("vector4", f"texture(u_tex[{slot}], {coords})")
    value = b.emit(call.out_type, f"{texel.expr}{_IMAGE_SWIZZLE[call.out_type]}")
    outside = [f"{uv}.{axis} < 0.0 || {uv}.{axis} > 1.0" for axis, mode in zip("xy", modes, strict=True)
               if mode == "constant"]
    if outside:
        value = b.emit(call.out_type, f"({' || '.join(outside)}) ? {b.glsl(default)} : {value.expr}")
    return value


def _normalmap(call: Call) -> Value:
    """A tangent-space normal texel ([0, 1] encoded) to a world normal, in the tangent frame of
    screen-space derivatives of position and texcoord (perturb_normal in surface.glsl)."""
    b = call.b
    texel, scale = call.arg("in", "vector3"), call.arg("scale")
    scale2 = convert(scale, "vector2", b)
    n = call.arg("normal", "vector3")
    decoded = b.emit("vector3", f"({b.glsl(texel)} * 2.0 - 1.0) * vec3({b.glsl(scale2)}, 1.0)")
    b.uv_names.append("st")
    return b.emit("vector3", f"perturb_normal(P, normalize({b.glsl(n)}), st, {decoded.expr})")


NODES: dict[str, Callable[[Call], Value]] = {
    "constant": _passthrough("value"),
    "dot": _passthrough("in"),
    "convert": _passthrough("in"),
    "add": _binary("+", lambda a, b: a + b),
    "subtract": _binary("-", lambda a, b: a - b),
    "multiply": _binary("*", lambda a, b: a * b),
    "divide": _binary("/", lambda a, b: a / b),
    "modulo": _func("mod", lambda a, b: a - b * np.floor(a / b), ("in1", "in2")),
    "power": _func("pow", np.power, ("in1", "in2"), same_type=True),
    "min": _func("min", np.minimum, ("in1", "in2")),
    "max": _func("max", np.maximum, ("in1", "in2")),
    "absval": _func("abs", np.abs),
    "floor": _func("floor", np.floor),
    "ceil": _func("ceil", np.ceil),
    "round": _func("round", lambda a: np.floor(a + 0.5)),
    "sign": _func("sign", np.sign),
    "sqrt": _func("sqrt", np.sqrt),
    "exp": _func("exp", np.exp),
    "ln": _func("log", np.log),
    "sin": _func("sin", np.sin),
    "cos": _func("cos", np.cos),
    "tan": _func("tan", np.tan),
    "asin": _func("asin", np.arcsin),
    "acos": _func("acos", np.arccos),
    "atan2": _func("atan", np.arctan2, ("iny", "inx"), same_type=True),
    "mix": _mix,
    "clamp": _clamp,
    "remap": _remap,
    "smoothstep": _smoothstep,
    "invert": _invert,
    "luminance": _luminance,
    "dotproduct": _dot_product,
    "crossproduct": _cross,
    "magnitude": _magnitude,
    "normalize": _normalize,
    "ifgreater": _conditional(">", lambda a, b: a > b),
    "ifgreatereq": _conditional(">=", lambda a, b: a >= b),
    "ifequal": _conditional("==", lambda a, b: a == b),
    "extract": _extract,
    "combine2": _combine(2),
    "combine3": _combine(3),
    "combine4": _combine(4),
    "swizzle": _swizzle,
    "rotate2d": _rotate2d,
    "texcoord": _texcoord,
    "position": _position,
    "normal": _normal,
    "geompropvalue": _geompropvalue,
    "image": _image,
    "normalmap": _normalmap,
}
