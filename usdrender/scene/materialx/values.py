"""Values flowing through a MaterialX pattern graph while it is translated to GLSL: constants
(numpy, folded as far as every input of a node is constant) or GLSL expressions, and the builder
that collects a material's GLSL statements, its constant parameters, images and primvars.

The generated code depends only on the graph's structure: float constants that reach GLSL become
parameters (``u_graph_param``, set per material like its textures), so materials sharing a
graph's shape share one function case whatever their colours and files."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# MaterialX type -> GLSL type and component count
GLSL_TYPES = {"float": "float", "integer": "int", "boolean": "bool", "vector2": "vec2",
              "vector3": "vec3", "color3": "vec3", "vector4": "vec4", "color4": "vec4"}
SIZES = {"float": 1, "integer": 1, "boolean": 1, "vector2": 2, "vector3": 3, "color3": 3,
         "vector4": 4, "color4": 4}
MAX_PARAMS = 256  # floats per material: u_graph_param[64] (vec4) in shaders/common/surface.glsl


class GraphError(Exception):
    """The material cannot be translated at all (missing node definition, a cycle, too many
    parameters): the material falls back to its UsdPreviewSurface or displayColor."""


class Unsupported(Exception):  # noqa: N818 - a signal, caught where the node's input is read
    """A node usdrender does not evaluate: the input it feeds keeps its own value."""

    def __init__(self, node: str, why: str):
        super().__init__(f"{node}: {why}")
        self.node = node
        self.why = why


@dataclass(frozen=True)
class Value:
    """A typed value: ``const`` (numpy float64 vector for numeric types, int, bool, str, or a
    FileValue for filenames) or ``expr`` (a GLSL expression, usually a variable)."""

    type: str
    const: object = None
    expr: str | None = None

    @property
    def dynamic(self) -> bool:
        return self.expr is not None

    def floats(self) -> tuple[float, ...]:
        return tuple(float(c) for c in np.atleast_1d(np.asarray(self.const, dtype=np.float64)))


@dataclass(frozen=True)
class FileValue:
    path: str  # resolved ('' when the asset path is empty)
    authored: str
    color_space: str  # as authored ('' when none)


def const(type_: str, value) -> Value:
    """A constant of MaterialX type ``type_`` from a Python/Gf/MaterialX value."""
    if type_ in ("integer",):
        return Value(type_, int(value))
    if type_ == "boolean":
        return Value(type_, bool(value))
    if type_ in SIZES:
        arr = np.atleast_1d(np.asarray(value, dtype=np.float64)).reshape(-1)
        n = SIZES[type_]
        if arr.size == 1 and n > 1:
            arr = np.repeat(arr, n)
        return Value(type_, arr[:n].copy())
    return Value(type_, value)


def convert(v: Value, type_: str, builder: Builder | None = None) -> Value:
    """MaterialX convert semantics: a float fills every component; colour and vector of one size
    are the same; 2 -> 3 adds z = 0, 3 -> 4 adds 1, larger to smaller drops components."""
    if v.type == type_ or type_ not in SIZES or v.type not in SIZES:
        return v
    n_in, n_out = SIZES[v.type], SIZES[type_]
    if not v.dynamic:
        arr = np.atleast_1d(np.asarray(v.const, dtype=np.float64)).reshape(-1)
        if n_in == 1:
            return Value(type_, np.repeat(arr[:1], n_out) if n_out > 1 else arr[:1].copy())
        if n_out < n_in:
            return Value(type_, arr[:n_out].copy())
        pad = [0.0] if n_in == 2 else []
        return Value(type_, np.concatenate([arr, pad, [1.0] * (n_out - n_in - len(pad))])[:n_out])
    gl = GLSL_TYPES[type_]
    e = v.expr
    if v.type in ("integer", "boolean") or n_in == 1:
        return Value(type_, expr=f"{gl}(float({e}))" if v.type in ("integer", "boolean") and n_out == 1
                     else f"{gl}({e})")
    if n_out < n_in:
        return Value(type_, expr=f"({e}).{'xyzw'[:n_out]}" if n_out > 1 else f"({e}).x")
    if n_out == n_in:
        return Value(type_, expr=e)
    extra = ", 0.0" if n_in == 2 else ""
    ones = ", 1.0" * (n_out - n_in - (1 if n_in == 2 else 0))
    return Value(type_, expr=f"{gl}({e}{extra}{ones})")


@dataclass
class Image:
    """An image node's texture: its file, the default where it cannot be read, wraps, whether
    it is a colour (a tagged colour space applies) and its slot (u_tex[slot])."""

    file: FileValue
    default: tuple[float, float, float, float]
    wrap_s: str
    wrap_t: str
    colour: bool
    slot: int


@dataclass
class Builder:
    """One material's generated GLSL statements, parameters, images and primvar readers."""

    lines: list[str] = field(default_factory=list)
    params: list[float] = field(default_factory=list)
    images: list[Image] = field(default_factory=list)
    # (label, channel 'rgb' or 'a', varname, fallback floats): UsdPrimvarReader-like reads
    readers: list[tuple[str, str, str, tuple]] = field(default_factory=list)
    uv_names: list[str] = field(default_factory=list)  # texcoord / vector2 geomprops asked for
    # (file) -> why it cannot be read, or None; set by the evaluator (a missing file's image
    # reads its default)
    check_file: object = None

    def reader(self, label: str, channel: str, name: str, fallback: tuple) -> bool:
        """Claim the vertex primvar's ``channel`` for primvar ``name``: the first reader of a
        channel owns it, later readers of the same (name, fallback) share it, others do not
        (they read their fallback; graph warns)."""
        for _, ch, other, fb in self.readers:
            if ch == channel:
                ok = (other, fb) == (name, fallback)
                if not ok:
                    self.readers.append((label, channel + "-lost", name, fallback))
                return ok
        self.readers.append((label, channel, name, fallback))
        return True

    def param(self, values: tuple[float, ...]) -> list[str]:
        start = len(self.params)
        if start + len(values) > MAX_PARAMS:
            raise GraphError(f"more than {MAX_PARAMS} constants reach the shader")
        self.params.extend(values)
        return [f"u_graph_param[{i // 4}].{'xyzw'[i % 4]}" for i in range(start, start + len(values))]

    def glsl(self, v: Value) -> str:
        """A GLSL expression for ``v``; float constants become parameters."""
        if v.dynamic:
            return v.expr
        if v.type == "integer":
            return str(int(v.const))
        if v.type == "boolean":
            return "true" if v.const else "false"
        if v.type not in SIZES:
            raise Unsupported(str(v.const), f"a {v.type} value cannot reach the shader")
        comps = self.param(v.floats())
        return comps[0] if len(comps) == 1 else f"{GLSL_TYPES[v.type]}({', '.join(comps)})"

    def emit(self, type_: str, expr: str) -> Value:
        """A statement computing ``expr`` into a new variable."""
        if type_ not in GLSL_TYPES:
            raise Unsupported(expr[:40], f"type {type_} is not evaluated")
        name = f"g{len(self.lines)}"
        self.lines.append(f"{GLSL_TYPES[type_]} {name} = {expr};")
        return Value(type_, expr=name)
