"""MaterialX materials (``outputs:mtlx:surface``) read from their UsdShade networks: the surface
node mapped onto the G-buffer's surface model (docs/materials.md) and its pattern graph
translated to GLSL, node by node (nodes.py), with the node graphs the MaterialX library
defines for the other nodes inlined.

Node definitions come from the ``materialx`` package's standard libraries. The result is a
Material whose constant inputs are folded on the CPU and, when any input varies per pixel, a
MaterialGraph: GLSL statements that assign the Surface fields the graph drives, with its
constants, images and primvars."""

from __future__ import annotations

import contextlib
from functools import cache

import MaterialX as mx
import numpy as np
from pxr import Sdf, Usd, UsdShade

from usdrender.scene.materialx.nodes import NODES, Call
from usdrender.scene.materialx.surfaces import SURFACES, Field
from usdrender.scene.materialx.values import (
    SIZES,
    Builder,
    FileValue,
    GraphError,
    Unsupported,
    Value,
    const,
    convert,
)
from usdrender.scene.textures import anchored_path, asset_color_space

# geomprops of unconnected inputs (MaterialX defaultgeomprop) as the fragment sees them
_GEOMPROPS = {"UV0": Value("vector2", expr="st"), "Nworld": Value("vector3", expr="N"),
              "Nobject": Value("vector3", expr="N"), "Pworld": Value("vector3", expr="P"),
              "Pobject": Value("vector3", expr="P")}


@cache
def library() -> mx.Document:
    """MaterialX's standard node definitions (stdlib, pbrlib, bxdf), loaded once."""
    lib = mx.createDocument()
    mx.loadLibraries(mx.getDefaultDataLibraryFolders(), mx.getDefaultDataSearchPath(), lib)
    return lib


def nodedef(node_id: str) -> mx.NodeDef | None:
    return library().getNodeDef(node_id) if node_id else None


def is_materialx_surface(shader: UsdShade.Shader) -> bool:
    return str(shader.GetIdAttr().Get() or "").startswith("ND_")


def _python(value):
    """A USD or MaterialX value as plain Python (tuples for vectors and colours)."""
    if isinstance(value, (bool, int, float, str)):
        return value
    try:
        return tuple(float(c) for c in value)
    except TypeError:
        return value


def _usable_number(type_: str, value) -> bool:
    """Whether an authored value is a ``type_`` whose numbers are finite as float32."""
    try:
        number = const(type_, _python(value))
    except (TypeError, ValueError, OverflowError):
        return False
    if type_ in ("integer", "boolean"):
        return True
    with np.errstate(over="ignore", invalid="ignore"):
        return bool(np.isfinite(np.asarray(number.const, np.float64).astype(np.float32)).all())


class UsdNode:
    """A UsdShade shader prim in a MaterialX network."""

    def __init__(self, shader: UsdShade.Shader, time: Usd.TimeCode):
        self.shader = shader
        self.time = time
        self.key = str(shader.GetPath())
        self.name = self.key
        node_id = str(shader.GetIdAttr().Get() or "")
        self.nodedef = nodedef(node_id)
        if self.nodedef is None:
            raise GraphError(f"no MaterialX node definition {node_id!r} (shader {self.key})")

    def source(self, name: str):
        """('node', UsdNode, output) or ('value', value, attr) for an input, or None."""
        inp = self.shader.GetInput(name)
        if not inp:
            return None
        producers = inp.GetValueProducingAttributes()
        if inp.HasConnectedSource() and not producers:
            _check_unvalued(inp, self.key, name)
            return None  # connected to interface inputs that hold no value: the default
        for attr in producers:
            if UsdShade.Output.IsOutput(attr):
                return "node", UsdNode(UsdShade.Shader(attr.GetPrim()), self.time), attr.GetBaseName()
            value = attr.Get(self.time)
            return None if value is None else ("value", value, UsdShade.Input(attr))
        value = inp.Get(self.time)
        return None if value is None else ("value", value, inp)

    def own_value(self, name: str):
        """The value authored on the input itself (used when what it connects to cannot be)."""
        inp = self.shader.GetInput(name)
        value = inp.Get(self.time) if inp else None
        return None if value is None else ("value", value, inp)


def _check_unvalued(inp: UsdShade.Input, node: str, name: str) -> None:
    """A connected input without a value-producing attribute: fine where the chain ends at
    interface inputs that hold no value (as usdMtlx declares every input); GraphError for a
    dangling connection or a cycle."""
    seen: set[str] = set()
    pending = [inp]
    while pending:
        current = pending.pop()
        key = str(current.GetAttr().GetPath())
        if key in seen:
            raise GraphError(f"{node}.inputs:{name} is part of a connection cycle")
        seen.add(key)
        sources, invalid = current.GetConnectedSources()
        if invalid:
            raise GraphError(f"{node}.inputs:{name} connects to {invalid[0]}, which does not exist")
        for info in sources:
            if info.sourceType == UsdShade.AttributeType.Output:
                raise GraphError(f"{node}.inputs:{name} is part of a connection cycle")
            upstream = info.source.GetInput(info.sourceName)
            if upstream and upstream.HasConnectedSource():
                pending.append(upstream)


class LibraryNode:
    """A node inside a node graph of the MaterialX library (an inlined implementation):
    ``prefix`` keeps each inlining apart, ``name`` is the authored node messages name."""

    def __init__(self, element: mx.Node, graph: mx.NodeGraph, bindings: dict[str, Value], prefix: str,
                 name: str):
        self.element, self.graph, self.bindings, self.prefix = element, graph, bindings, prefix
        self.key = f"{prefix}|{element.getName()}"
        self.name = name
        self.nodedef = element.getNodeDef()
        if self.nodedef is None:
            raise GraphError(f"library node {element.getNamePath()} has no node definition")

    def source(self, name: str):
        inp = self.element.getInput(name)
        if inp is None:
            return None
        if inp.getInterfaceName():
            bound = self.bindings.get(inp.getInterfaceName())
            return None if bound is None else ("bound", bound, None)
        if inp.getNodeName():
            upstream = self.graph.getNode(inp.getNodeName())
            return "node", LibraryNode(upstream, self.graph, self.bindings, self.prefix, self.name), \
                inp.getOutputString() or "out"
        return "value", _python(inp.getValue()), None

    def own_value(self, name: str):
        return None


class Evaluator:
    """Evaluates node outputs into Values for one material, warning once per unsupported node."""

    def __init__(self, material: str, time: Usd.TimeCode, builder: Builder, warn):
        self.material = material
        self.time = time
        self.b = builder
        self.warn = warn  # warn(message, bad_input)
        self.memo: dict[tuple[str, str], Value] = {}
        self.active: set[tuple[str, str]] = set()
        self.warned: set[str] = set()
        self.upstream_first = False  # _upstream_first is running

    def output(self, node, output: str) -> Value:
        key = (node.key, output)
        if key in self.memo:
            return self.memo[key]
        if key in self.active:
            raise GraphError(f"{node.name} is part of a connection cycle")
        if not self.active and not self.upstream_first and isinstance(node, UsdNode):
            self._upstream_first(node, output)  # the outermost call: no deep recursion after
            if key in self.memo:
                return self.memo[key]
        self.active.add(key)
        try:
            value = self._evaluate(node, output)
        finally:
            self.active.discard(key)
        self.memo[key] = value
        return value

    def _upstream_first(self, node: UsdNode, output: str) -> None:
        """Evaluate the authored nodes upstream of ``node`` bottom-up with a stack of our own,
        in the order the recursion would (inputs in definition order, depth first), so that
        evaluating ``node`` recurses through memoized values only: a chain of 300 nodes
        exceeded Python's recursion limit. Errors are left for the evaluation to meet where
        it always did (a cycle is named; an unsupported node warns where it is read)."""
        self.upstream_first = True
        try:
            stack: list[tuple[UsdNode, str, bool]] = [(node, output, False)]
            state: dict[tuple[str, str], bool] = {}  # False: inputs pending, True: done
            while stack:
                current, out, ready = stack.pop()
                key = (current.key, out)
                if key in self.memo:
                    continue
                if ready:
                    with contextlib.suppress(Unsupported):  # its readers warn and fall back
                        self.output(current, out)
                    state[key] = True
                    continue
                if key in state:
                    if not state[key]:  # on the path: a cycle, named by the evaluation
                        raise GraphError(f"{current.name} is part of a connection cycle")
                    continue
                state[key] = False
                stack.append((current, out, True))
                upstream = []
                for nd_input in current.nodedef.getActiveInputs():
                    try:
                        source = current.source(nd_input.getName())
                    except (GraphError, Unsupported):
                        break  # the evaluation meets it in the recursion's order
                    if source is not None and source[0] == "node":
                        upstream.append((source[1], source[2], False))
                stack.extend(reversed(upstream))  # the first input is evaluated first
        finally:
            self.upstream_first = False

    def _evaluate(self, node, output: str) -> Value:
        nd = node.nodedef
        outputs = {o.getName(): o.getType() for o in nd.getActiveOutputs()}
        if output not in outputs:
            output = next(iter(outputs)) if len(outputs) == 1 else output
        if output not in outputs:
            raise Unsupported(node.name, f"has no output {output!r}")
        category = nd.getNodeString()
        args = {i.getName(): self.input(node, i) for i in nd.getActiveInputs()}
        if category in NODES:
            return NODES[category](Call(self.b, node.name, category, outputs[output], output, args))
        impl = nd.getImplementation("genglsl")
        if isinstance(impl, mx.NodeGraph):
            return self._inline(impl, node, args, output)
        raise Unsupported(node.name, f"MaterialX node {category!r} ({nd.getName()}) is not evaluated")

    def _inline(self, graph: mx.NodeGraph, node, args: dict[str, Value], output: str) -> Value:
        out = graph.getOutput(output)
        if out is None:
            raise Unsupported(node.name, f"library graph {graph.getName()} has no output {output}")
        if out.getInterfaceName():
            return args[out.getInterfaceName()]
        inner = graph.getNode(out.getNodeName())
        if inner is None:
            raise Unsupported(node.name, f"library graph {graph.getName()} output {output} is unconnected")
        lib_node = LibraryNode(inner, graph, args, node.key, node.name)
        return convert(self.output(lib_node, out.getOutputString() or "out"), out.getType(), self.b)

    def input(self, node, nd_input: mx.Input) -> Value:
        """An input's Value: what it connects to, else its value, else the definition's default
        (or geomprop). A connection usdrender cannot evaluate leaves the input its own value."""
        name = nd_input.getName()
        try:
            return self._source_value(node.source(name), nd_input, node)
        except Unsupported as exc:
            if isinstance(node, LibraryNode):
                raise  # inside an inlined library graph: the authored node's input decides
            if exc.node not in self.warned:
                self.warned.add(exc.node)
                self.warn(f"{self.material}: {exc}; the value of {node.name}.{name} is used instead",
                          False)
            return self._source_value(node.own_value(name), nd_input, node)

    def _source_value(self, source, nd_input: mx.Input, node) -> Value:
        type_ = nd_input.getType()
        if source is None:
            return self.default(nd_input)
        kind, payload, attr = source
        if kind == "node":
            return convert(self.output(payload, attr), type_, self.b)
        if kind == "bound":
            return convert(payload, type_, self.b)
        if type_ in SIZES and not _usable_number(type_, payload):
            # NaN reaches the shader as black or NaN pixels; text cannot be folded at all
            self.warn(f"{self.material}: {node.name}.inputs:{nd_input.getName()} = {payload!r} is "
                      f"not a finite {type_}; its default is used", True)
            return self.default(nd_input)
        return self.typed(type_, payload, attr)

    def typed(self, type_: str, value, attr) -> Value:
        if type_ == "filename":
            if isinstance(value, Sdf.AssetPath):
                path = anchored_path(value, [attr.GetAttr()] if attr is not None else [],
                                     self.time)
                space = asset_color_space(attr) if attr is not None else ""
                return Value("filename", FileValue(path, value.path, space))
            return Value("filename", FileValue(str(value), str(value), ""))
        if type_ in SIZES:
            return const(type_, _python(value))
        return Value(type_, str(value) if value is not None else "")

    def default(self, nd_input: mx.Input) -> Value:
        geomprop = nd_input.getDefaultGeomPropString()
        if geomprop:
            if geomprop == "UV0":
                self.b.uv_names.append("st")
            # tangents and bitangents are not evaluated (normal maps take the derivative frame)
            return _GEOMPROPS.get(geomprop, const(nd_input.getType(), 0.0))
        type_ = nd_input.getType()
        if not nd_input.getValueString():
            return const(type_, 0.0) if type_ in SIZES else Value(type_, "")
        return self.typed(type_, _python(nd_input.getValue()), None)

    def surface_input(self, node: UsdNode, name: str) -> Value:
        nd_input = node.nodedef.getActiveInput(name)
        if nd_input is None:
            raise GraphError(f"{node.nodedef.getName()} has no input {name}")
        return self.input(node, nd_input)

    def op(self, category: str, out_type: str, **args: Value) -> Value:
        """A node the surface mapping applies (folded when its inputs are constant)."""
        return NODES[category](Call(self.b, "<surface mapping>", category, out_type, "out", args))


def translate_surface(shader: UsdShade.Shader, material: str, time: Usd.TimeCode, warn,
                      check_file) -> tuple[dict[str, Value], Builder]:
    """The mapped UsdPreviewSurface-model inputs (Values) of a MaterialX surface shader and the
    builder holding the GLSL they need; GraphError when it cannot be translated."""
    node = UsdNode(shader, time)
    mapping = SURFACES.get(node.nodedef.getName())
    if mapping is None:
        raise GraphError(f"surface {node.nodedef.getName()} is not one of {', '.join(SURFACES)}")
    builder = Builder(check_file=check_file)
    ev = Evaluator(material, time, builder, warn)
    fields = mapping(lambda name: ev.surface_input(node, name), ev.op)
    return fields, builder


def field_code(builder: Builder, fields: dict[str, Value]) -> tuple[dict, list[str], tuple[str, ...]]:
    """Constants for the Material's fields and GLSL assignments for the per-pixel ones."""
    constants: dict = {}
    lines: list[str] = []
    driven: list[str] = []
    for name, value in fields.items():
        spec = Field.BY_NAME[name]
        if value.dynamic:
            lines.append(spec.assign(builder.glsl(convert(value, spec.type, builder))))
            driven.append(name)
        elif spec.material_field is not None:
            constants[spec.material_field] = spec.python(convert(value, spec.type))
    return constants, lines, tuple(driven)


__all__ = ["GraphError", "field_code", "is_materialx_surface", "library", "nodedef",
           "translate_surface"]
