"""MaterialX documents referenced from USD (``references = @look.mtlx@</MaterialX/Materials>``).

usd-core has no .mtlx file-format plugin, so such references fail to compose. Each referenced
document is read with the ``materialx`` package and written into an anonymous USD layer laid
out as OpenUSD's usdMtlx plugin lays it out (``/MaterialX/Materials/<material>`` holding the
surface shader and its node graphs as UsdShade prims, ``info:id`` the MaterialX node definition,
file inputs absolute with their colour space as ``colorSpace`` metadata); the session layer then
references that layer wherever the stage references the document. From there the material is a
UsdShade MaterialX network like any authored in USD (usdrender/scene/materialx/graph.py)."""

from __future__ import annotations

import contextlib
import os

import MaterialX as mx
from pxr import Gf, Sdf, Usd

from usdrender import log
from usdrender.scene.materialx.graph import library
from usdrender.scene.texture_files import not_regular
from usdrender.usd_diagnostics import explain

_SDF_TYPES = {
    "float": Sdf.ValueTypeNames.Float, "integer": Sdf.ValueTypeNames.Int,
    "boolean": Sdf.ValueTypeNames.Bool, "color3": Sdf.ValueTypeNames.Color3f,
    "color4": Sdf.ValueTypeNames.Color4f, "vector2": Sdf.ValueTypeNames.Float2,
    "vector3": Sdf.ValueTypeNames.Float3, "vector4": Sdf.ValueTypeNames.Float4,
    "string": Sdf.ValueTypeNames.String, "filename": Sdf.ValueTypeNames.Asset,
    "matrix33": Sdf.ValueTypeNames.Matrix3d, "matrix44": Sdf.ValueTypeNames.Matrix4d,
}
_NUMBERS = ("float", "integer", "boolean", "color3", "color4", "vector2", "vector3", "vector4")
_GF = {"color3": Gf.Vec3f, "vector3": Gf.Vec3f, "color4": Gf.Vec4f, "vector4": Gf.Vec4f,
       "vector2": Gf.Vec2f}
# translated documents by file and modification time, kept alive for the stages referencing them
_LAYERS: dict[tuple[str, float], Sdf.Layer | str] = {}


def _python(value, type_: str):
    if type_ in _GF:
        return _GF[type_](*[float(c) for c in value])
    if type_ == "float":
        return float(value)
    if type_ == "integer":
        return int(value)
    if type_ == "boolean":
        return bool(value)
    return value


class _Writer:
    """Writes one document's materials as UsdShade prims into ``layer``."""

    def __init__(self, doc: mx.Document, folder: str, layer: Sdf.Layer, source: str = ""):
        self.doc, self.folder, self.layer, self.source = doc, folder, layer, source
        self.written: set[str] = set()
        # nodes whose prims are made and whose inputs are still to write: a work list, not
        # recursion, so a chain of any length is written (1,000 nodes exceeded Python's limit)
        self.pending: list[tuple] = []

    def prim(self, path: str, type_name: str) -> Sdf.PrimSpec:
        spec = Sdf.CreatePrimInLayer(self.layer, path)
        spec.specifier = Sdf.SpecifierDef
        spec.typeName = type_name
        return spec

    def attr(self, prim: Sdf.PrimSpec, name: str, type_: str) -> Sdf.AttributeSpec:
        existing = prim.attributes.get(name)
        if existing:
            return existing
        return Sdf.AttributeSpec(prim, name, _SDF_TYPES.get(type_, Sdf.ValueTypeNames.Token))

    def output(self, prim_path: str, node: mx.Node, name: str) -> Sdf.Path:
        """The output attribute ``name`` of a written node, created with its definition's type."""
        nd = node.getNodeDef()
        out = nd.getActiveOutput(name) if nd else None
        type_ = out.getType() if out else node.getType()
        spec = self.layer.GetPrimAtPath(prim_path)
        self.attr(spec, f"outputs:{name}", type_)
        return Sdf.Path(prim_path).AppendProperty(f"outputs:{name}")

    def node(self, node: mx.Node, parent: str, graph: mx.NodeGraph | None, graph_path: str | None) -> str:
        path = f"{parent}/{node.getName()}"
        if path in self.written:
            return path
        self.written.add(path)
        spec = self.prim(path, "Shader")
        nd = node.getNodeDef()
        node_id = nd.getName() if nd else f"<no definition for {node.getCategory()} ({node.getType()})>"
        Sdf.AttributeSpec(spec, "info:id", Sdf.ValueTypeNames.Token, variability=Sdf.VariabilityUniform
                          ).default = node_id
        self.pending.append((spec, path, node, graph, graph_path, parent))
        return path

    def drain(self) -> None:
        """Write the inputs of the nodes made so far, and of the upstream nodes they reach."""
        while self.pending:
            spec, path, node, graph, graph_path, parent = self.pending.pop()
            for inp in node.getInputs():
                self.input(spec, path, inp, graph, graph_path, parent)

    def input(self, spec: Sdf.PrimSpec, path: str, inp: mx.Input, graph, graph_path, parent: str) -> None:
        type_ = inp.getType()
        attr = self.attr(spec, f"inputs:{inp.getName()}", type_)
        if inp.getInterfaceName() and graph_path is not None:
            iface = graph.getInput(inp.getInterfaceName())
            graph_spec = self.layer.GetPrimAtPath(graph_path)
            target = self.attr(graph_spec, f"inputs:{inp.getInterfaceName()}", type_)
            if iface is not None and iface.getValueString():
                self.value(target, iface, type_)
            attr.connectionPathList.Prepend(target.path)
            return
        if inp.getNodeName():
            scope = graph if graph is not None else self.doc
            upstream = scope.getNode(inp.getNodeName())
            if upstream is not None:
                up_path = self.node(upstream, parent, graph, graph_path)
                out = inp.getOutputString() or "out"
                attr.connectionPathList.Prepend(self.output(up_path, upstream, out))
            return
        if inp.getNodeGraphString():
            ng = self.doc.getNodeGraph(inp.getNodeGraphString())
            if ng is not None:
                owner = parent if graph is None else str(Sdf.Path(parent).GetParentPath())
                ng_path = self.nodegraph(ng, owner)
                out = inp.getOutputString() or (ng.getOutputs()[0].getName() if ng.getOutputs() else "out")
                attr.connectionPathList.Prepend(Sdf.Path(ng_path).AppendProperty(f"outputs:{out}"))
            return
        if inp.getValueString():
            self.value(attr, inp, type_)

    def value(self, attr: Sdf.AttributeSpec, inp: mx.Input, type_: str) -> None:
        if type_ == "filename":
            attr.default = Sdf.AssetPath(self.file(inp))
            space = inp.getActiveColorSpace()
            if space:
                attr.SetInfo("colorSpace", space)
            return
        value = inp.getValue()
        if value is None and type_ in _NUMBERS:  # MaterialX parses neither "nan" nor text
            log.warn(f"MaterialX document {self.source}: {inp.getParent().getNamePath()}."
                     f"{inp.getName()} = {inp.getValueString()!r} is not a {type_}; its default "
                     "is used", True)
            return
        with contextlib.suppress(Exception):  # an odd value (a matrix, ...): left unset
            attr.default = _python(value, type_)

    def file(self, inp: mx.Input) -> str:
        """An absolute file path: MaterialX's fileprefix applies, unless only the unprefixed
        path exists (usdMtlx ignores fileprefix, so files authored for it repeat the prefix)."""
        raw = inp.getValueString()
        if "<UDIM>" not in raw and os.path.isabs(raw):
            return raw
        prefixed = os.path.normpath(os.path.join(self.folder, inp.getActiveFilePrefix() + raw))
        plain = os.path.normpath(os.path.join(self.folder, raw))
        def exists(p: str) -> bool:
            return os.path.exists(p.replace("<UDIM>", "1001"))

        return plain if not exists(prefixed) and exists(plain) else prefixed

    def nodegraph(self, ng: mx.NodeGraph, parent: str) -> str:
        path = f"{parent}/{ng.getName()}"
        if path in self.written:
            return path
        self.written.add(path)
        spec = self.prim(path, "NodeGraph")
        for out in ng.getOutputs():
            attr = self.attr(spec, f"outputs:{out.getName()}", out.getType())
            if out.getNodeName():
                inner = ng.getNode(out.getNodeName())
                if inner is not None:
                    inner_path = self.node(inner, path, ng, path)
                    name = out.getOutputString() or "out"
                    attr.connectionPathList.Prepend(self.output(inner_path, inner, name))
        return path

    def materials(self) -> None:
        self.prim("/MaterialX", "Scope")
        self.prim("/MaterialX/Materials", "Scope")
        for material in self.doc.getMaterialNodes():
            surface = material.getInput("surfaceshader")
            node = surface.getConnectedNode() if surface is not None else None
            if node is None:
                continue
            path = f"/MaterialX/Materials/{material.getName()}"
            spec = self.prim(path, "Material")
            shader = self.node(node, path, None, None)
            self.drain()
            out = self.attr(spec, "outputs:mtlx:surface", "surfaceshader")
            out.connectionPathList.Prepend(self.output(shader, node, "out"))


def translate(path: str) -> Sdf.Layer | str:
    """The document as a USD layer, or the one-line reason it cannot be read."""
    try:
        key = (path, os.path.getmtime(path))
    except OSError:
        return "no such file"
    problem = not_regular(path)
    if problem:  # a FIFO would block the XML reader for ever
        return f"is {problem}"
    if key not in _LAYERS:
        doc = mx.createDocument()
        try:
            mx.readFromXmlFile(doc, path)
        except Exception as exc:  # noqa: BLE001 - MaterialX raises its own exception types
            _LAYERS[key] = f"does not parse ({' '.join(str(exc).split())[:160]})"
            return _LAYERS[key]
        doc.setDataLibrary(library())
        layer = Sdf.Layer.CreateAnonymous(os.path.basename(path) + ".usda")
        with Sdf.ChangeBlock():
            _Writer(doc, os.path.dirname(os.path.abspath(path)), layer, path).materials()
        layer.defaultPrim = "MaterialX"
        _LAYERS[key] = layer
    return _LAYERS[key]


def _mtlx_references(stage: Usd.Stage, dependencies: set[str]):
    """(stage prim, resolved document, target prim path) of every reference to a document."""
    found = []
    for prim in Usd.PrimRange.Stage(stage, Usd.PrimAllPrimsPredicate):
        if not prim.HasAuthoredReferences():
            continue
        for spec in prim.GetPrimStack():
            refs = spec.referenceList
            for ref in list(refs.prependedItems) + list(refs.appendedItems) + list(refs.explicitItems):
                asset = ref.assetPath
                if not asset.lower().endswith(".mtlx"):
                    continue
                resolved = os.path.normpath(spec.layer.ComputeAbsolutePath(asset))
                if resolved in dependencies or os.path.exists(resolved):
                    found.append((prim, resolved, ref.primPath))
    return found


def _detach(stage: Usd.Stage) -> None:
    """Remove the session layer's references to translated documents (a session re-attaches
    after changing variant selections, which may change the documents referenced)."""
    translated = {layer.identifier for layer in _LAYERS.values() if not isinstance(layer, str)}
    session = stage.GetSessionLayer()
    specs = []
    session.Traverse(Sdf.Path.absoluteRootPath, lambda path: specs.append(path)
                     if path.IsPrimPath() else None)
    with Sdf.ChangeBlock():
        for path in specs:
            refs = session.GetPrimAtPath(path).referenceList
            for ref in list(refs.prependedItems):
                if ref.assetPath in translated:
                    refs.prependedItems.remove(ref)


def attach_materialx(stage: Usd.Stage) -> set[str]:
    """Reference the translation of every MaterialX document the stage references, from the
    session layer (replacing what an earlier call attached); the documents handled (resolved
    paths), whose failed USD references are then no composition problem. A document that
    cannot be read is warned about (bad input)."""
    _detach(stage)
    deps = set()
    for layer in stage.GetUsedLayers():
        for asset in layer.GetCompositionAssetDependencies():
            if asset.lower().endswith(".mtlx"):
                deps.add(os.path.normpath(layer.ComputeAbsolutePath(asset)))
    if not deps:
        return set()
    handled: set[str] = set()
    session = stage.GetSessionLayer()
    edits = []
    for prim, resolved, target in _mtlx_references(stage, deps):
        layer = translate(resolved)
        handled.add(resolved)
        explain(f"@{resolved}@")  # USD's own "could not open asset" for it is answered here
        if isinstance(layer, str):
            log.warn(f"{prim.GetPath()}: MaterialX document {resolved} {layer}; the materials it "
                     "defines are missing (their prims fall back to displayColor)", True)
            continue
        if prim.IsInstanceProxy() or prim.IsInPrototype():
            log.warn(f"{prim.GetPath()}: MaterialX document {resolved} referenced inside an instance "
                     "is not read; its materials are missing", True)
            continue
        edits.append((prim.GetPath(), Sdf.Reference(layer.identifier, target or Sdf.Path("/MaterialX"))))
    with Sdf.ChangeBlock():
        for path, ref in edits:
            spec = Sdf.CreatePrimInLayer(session, path)
            if ref not in spec.referenceList.prependedItems:
                spec.referenceList.Prepend(ref)
    return handled
