"""Port wiring, without GL: every input port of every pass instance is bound to an output of
an earlier instance, culled passes are found, and the AOVs each instance offers are named.

A reference names a resource as ``instance.port``, ``instance`` (its primary output, else its
first), or an output's alias (``hdr.ssr``, ``lighting``, ``ssao``); the latest earlier
producer of a reference wins. An unwired port takes the first of its defaults that resolves;
PREVIOUS is the primary output of the nearest earlier pass that has one. An optional port
wired to an instance that offers nothing for this scene (shadow maps when no light casts)
stays unbound."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from usdrender.passes.base import (
    PREVIOUS,
    REGISTRY,
    AovSpec,
    Output,
    Reflection,
    RenderPass,
    SceneFeatures,
)


class WiringError(ValueError):
    """``index``: the pass instance at fault; ``port``: its input port, when one is;
    ``others``: the errors of later passes, so that a pipeline's are all reported at once."""

    def __init__(self, index: int, message: str, port: str | None = None):
        super().__init__(message)
        self.index, self.port = index, port
        self.cause = port  # errors of one pass with one cause are reported once
        self.others: list[WiringError] = []


@dataclass
class Node:
    """One wired pass instance."""

    index: int
    instance: RenderPass
    reflection: Reflection
    inputs: dict[str, str] = field(default_factory=dict)  # port -> "producer.port"
    aovs: dict[str, AovSpec] = field(default_factory=dict)  # offered name -> declared spec
    culled: bool = False

    @property
    def name(self) -> str:
        return self.instance.name


def resource_key(instance: str, port: str) -> str:
    return f"{instance}.{port}"


@dataclass
class Wiring:
    nodes: list[Node]
    features: SceneFeatures | None = None  # what it was wired for (None: validation)

    def producer(self, key: str) -> tuple[Node, str]:
        instance, _, port = key.rpartition(".")
        return next(n for n in self.nodes if n.name == instance), port

    def aov_owner(self, name: str) -> Node | None:
        """The last live instance offering AOV ``name``: later passes refine earlier results."""
        owner = None
        for node in self.nodes:
            if not node.culled and name in node.aovs:
                owner = node
        return owner

    def offered(self, asked: tuple[str, ...] | list[str] = ()) -> dict[str, AovSpec]:
        """Every AOV name a live instance offers, with the spec of its owner; and those of
        ``asked`` that a family (``lightgroup_*``, named per scene) stands for."""
        out: dict[str, AovSpec] = {}
        for node in self.nodes:
            if not node.culled:
                for name, spec in node.aovs.items():
                    out[name] = spec.renamed(name) if spec.name != name else spec
        for name in asked:
            family = next((spec for offered, spec in out.items() if in_family(name, offered)), None)
            if name not in out and family is not None:
                out[name] = family.renamed(name)
        return out

    def live(self) -> list[Node]:
        return [n for n in self.nodes if not n.culled]

    def allocates(self, node: Node, output: Output) -> bool:
        """Whether the graph allocates ``output`` of live ``node``: an on-demand output only
        where a live pass reads it."""
        key = resource_key(node.name, output.name)
        return not output.on_demand or any(key in n.inputs.values() for n in self.live())


def in_family(name: str, offered: str) -> bool:
    """Whether AOV ``name`` is one of the family ``offered`` names (``lightgroup_*``: the
    AOVs a pass can name only once it sees the scene)."""
    return offered.endswith("*") and name.startswith(offered[:-1]) and len(name) > len(offered) - 1


def _offered_aovs(instance: RenderPass, reflection: Reflection) -> dict[str, AovSpec]:
    """AOVs under the names this instance offers them: an AOV named after the pass type takes
    the instance's name (a second ssao named ao_wide writes ao_wide.exr)."""
    out = {}
    for spec in reflection.aovs:
        name = instance.name if spec.name == instance.type_name else spec.name
        out[name] = spec
    return out


class _Producers:
    def __init__(self):
        self.refs: dict[str, str] = {}
        self.last_primary: str | None = None

    def add(self, node: Node) -> None:
        outputs = node.reflection.outputs
        for out in outputs:
            key = resource_key(node.name, out.name)
            self.refs[key] = key
            if out.alias:
                self.refs[out.alias] = key
            if out.primary:
                self.last_primary = key
        main = node.reflection.primary or (outputs[0] if outputs else None)
        if main is not None:  # the instance's name alone: its primary (else first) output
            self.refs[node.name] = resource_key(node.name, main.name)

    def resolve(self, ref: str) -> str | None:
        if ref == PREVIOUS:
            return self.last_primary
        return self.refs.get(ref)


def _describe(ref: str) -> str:
    return "the previous pass's image" if ref == PREVIOUS else repr(ref)


def wire(instances: list[RenderPass], explicit: list[dict[str, str | None]],
         features: SceneFeatures | None = None, requested: list[str] | None = None) -> Wiring:
    """Bind every input; with ``requested`` AOVs, mark the passes nothing needs as culled
    (and tell the passes, through ``features.aovs``, which AOVs are read)."""
    if features is not None and requested is not None:
        features = replace(features, aovs=frozenset(requested))
    nodes = [Node(i, p, p.reflect(features)) for i, p in enumerate(instances)]
    silent = set()  # instances that declare no output for this scene
    producers = _Producers()
    errors: list[WiringError] = []  # a port in error stays unbound and the wiring goes on
    for node, wired in zip(nodes, explicit, strict=True):
        ports = {port.name: port for port in node.reflection.inputs}
        for name in wired:
            if name not in ports:
                errors.append(WiringError(node.index, f"pass {node.name} has no input port "
                                          f"{name!r} (ports: {', '.join(ports) or 'none'})", name))
        for port in node.reflection.inputs:
            if port.name in wired and wired[port.name] is None:  # unwired on purpose (null)
                if not port.optional:
                    errors.append(WiringError(node.index, f"pass {node.name} needs its input "
                                              f"{port.name!r}", port.name))
                continue
            refs = (wired[port.name],) if port.name in wired else port.default
            key = next((k for k in map(producers.resolve, refs) if k is not None), None)
            if key is not None:
                node.inputs[port.name] = key
            elif port.optional and refs[0] in silent:
                continue
            elif port.name in wired or not port.optional:
                error = WiringError(node.index, _unresolved(node, refs[0], nodes), port.name)
                error.cause = refs[0].split(".")[0]  # one missing pass, however many ports
                errors.append(error)
        node.aovs = _offered_aovs(node.instance, node.reflection)
        producers.add(node)
        if not node.reflection.outputs:
            silent.add(node.name)
    if errors:
        first = list({(e.index, e.cause): e for e in reversed(errors)}.values())[::-1]
        first[0].others = first[1:]
        raise first[0]
    wiring = Wiring(nodes, features)
    if requested is not None:
        _cull(wiring, requested)
    return wiring


def _unresolved(node: Node, ref: str, nodes: list[Node]) -> str:
    later = None
    if ref != PREVIOUS:
        probe = _Producers()
        for other in nodes[node.index + 1:]:
            probe.add(other)
            if probe.resolve(ref) is not None:
                later = other.name
                break
    text = f"pass {node.name} reads {_describe(ref)}, which no earlier pass produces"
    if later:
        return f"{text}; pass {later} produces it later, move it before {node.name}"
    makers = first_image_types() if ref == PREVIOUS else producer_types(ref)
    hint = f" ({' or '.join(makers)})" if makers else ""
    return f"{text}; add a pass that produces it{hint} before {node.name}"


def producer_types(ref: str) -> list[str]:
    """Registered pass types whose default instance produces ``ref``."""
    found = []
    for type_name, cls in REGISTRY.items():
        probe = _Producers()
        instance = cls.example()
        probe.add(Node(0, instance, instance.reflect(None)))
        key = probe.resolve(ref)
        if key is not None and ref != PREVIOUS:
            found.append(type_name)
    return sorted(found)


def first_image_types() -> list[str]:
    """Registered pass types that make an image from the scene (lighting, forward)."""
    return sorted(name for name, cls in REGISTRY.items() if cls.renders_scene)


def _cull(wiring: Wiring, requested: list[str]) -> None:
    """Keep the owners of requested AOVs and, transitively, the producers of their inputs."""
    needed: set[int] = set()
    stack = [owner.index for name in requested if (owner := wiring.aov_owner(name)) is not None]
    while stack:
        index = stack.pop()
        if index in needed:
            continue
        needed.add(index)
        for key in wiring.nodes[index].inputs.values():
            stack.append(wiring.producer(key)[0].index)
    for node in wiring.nodes:
        node.culled = node.index not in needed


def resource_bytes(wiring: Wiring, width: int, height: int) -> int:
    """Bytes of every texture the live passes declare (outputs, internal and persistent) at a
    frame of width x height."""
    total = 0
    for node in wiring.live():
        refl = node.reflection
        formats = [o.format for o in refl.outputs if wiring.allocates(node, o)] + \
            list(refl.internal.values()) + list(refl.persistent.values())
        total += sum(f.bytes(width, height) for f in formats)
    return total
