"""The render graph: a wiring's live pass instances on one session's GPU resources, with every
declared texture allocated (and counted by the memory check), set up once, run once per frame,
timed per pass, and released as a whole."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Protocol

from usdrender.framegraph.context import GraphPassContext
from usdrender.framegraph.wiring import Node, Wiring, resource_key
from usdrender.gpu.textures import allocate
from usdrender.passes.base import AovImage, AovSpec, Resource

if TYPE_CHECKING:
    import moderngl

    from usdrender.framegraph.persistent import PersistentStore
    from usdrender.gpu.scene_buffers import GpuScene
    from usdrender.gpu.shaders import ProgramCache


class GraphHost(Protocol):
    """The GPU resources a graph runs on (a RenderSession provides them)."""

    ctx: moderngl.Context
    programs: ProgramCache
    gpu_scene: GpuScene
    persistent: PersistentStore
    reuse_results: bool

    def ocio_program(self, processor): ...


class RenderGraph:
    def __init__(self, wiring: Wiring, host: GraphHost, size: tuple[int, int], colour=None):
        """``wiring``: wired for the scene's features with the AOVs that will be read, so that
        the passes nothing needs for them are culled."""
        self.host = host
        self.ctx, self.programs = host.ctx, host.programs
        self.gpu_scene = host.gpu_scene
        self.size, self.colour = size, colour
        self.camera = None  # set per frame by the renderer
        self.stats: dict = {}
        self.wiring = wiring
        self.features = wiring.features
        self.nodes: list[Node] = self.wiring.live()
        # per resource key: a texture, or the kept object of a Resource output
        self.textures: dict[str, object] = {}
        self.private: dict[tuple[str, str], moderngl.Texture] = {}
        self._internal: list[moderngl.Texture] = []
        self.fresh: set[tuple[str, str]] = set()
        self.contexts: dict[str, GraphPassContext] = {}
        # NaN writes execute() took from the scene's counter itself (a ReusableGraph counts per
        # pass); the frame's count is this plus what is left in the counter
        self.counted_nonfinite = 0
        try:
            self._allocate()
            for node in self.nodes:
                self._setup_node(node)
        except BaseException:
            self.release()
            raise

    def _allocate(self) -> None:
        for node in self.nodes:
            refl = node.reflection
            for out in refl.outputs:
                if not self.wiring.allocates(node, out):
                    continue  # an on-demand output nothing reads: context.output gives None
                key = resource_key(node.name, out.name)
                if isinstance(out.format, Resource):
                    self.textures[key] = self.host.persistent.resource((node.name, out.name), out.format)
                    continue
                tex = allocate(self.ctx, out.format, self.size)
                self.textures[key] = tex
                self._internal.append(tex)
            for name, fmt in refl.internal.items():
                tex = allocate(self.ctx, fmt, self.size)
                self.private[(node.name, name)] = tex
                self._internal.append(tex)
            for name, fmt in refl.persistent.items():
                tex, new = self.host.persistent.texture((node.name, name), fmt, self.size)
                self.private[(node.name, name)] = tex
                if new:
                    self.fresh.add((node.name, name))

    def _setup_node(self, node: Node) -> None:
        self.contexts[node.name] = GraphPassContext(self, node)
        node.instance.setup(self.contexts[node.name])

    def _run_node(self, node: Node) -> float:
        """Execute one live pass; its milliseconds, wall time bracketed by ctx.finish()."""
        self.ctx.viewport = (0, 0, *self.size)  # a pass drawing maps of its own size resets it
        context = self.contexts[node.name]
        context.changed = True
        self.ctx.finish()
        start = time.perf_counter()
        node.instance.execute(context)
        self.ctx.finish()
        return (time.perf_counter() - start) * 1000.0

    @property
    def passes(self):
        """The live pass instances, in order."""
        return [n.instance for n in self.nodes]

    def instance(self, name: str):
        return next(n.instance for n in self.nodes if n.name == name)

    def resource(self, key: str):
        """What the live graph holds under ``instance.port`` (a texture or a kept object)."""
        return self.textures[key]

    def execute(self) -> dict[str, float]:
        """Run every live pass once; milliseconds per pass instance, wall time bracketed by
        ctx.finish() (GL timer queries are unusable on llvmpipe)."""
        timings = {node.name: self._run_node(node) for node in self.nodes}
        self.fresh.clear()
        return timings

    # -- AOVs ---------------------------------------------------------------------------------
    def aov_owner(self, name: str) -> Node | None:
        owner = self.wiring.aov_owner(name)
        return owner if owner is not None and not owner.culled else None

    def aov_spec(self, name: str) -> AovSpec:
        owner = self.aov_owner(name)
        if owner is None:
            raise KeyError(name)
        spec = owner.aovs[name]
        return spec if spec.name == name else spec.renamed(name)

    def aov_specs(self) -> dict[str, AovSpec]:
        return {name: self.aov_spec(name) for name in self.wiring.offered()
                if self.aov_owner(name) is not None}

    def read_aov(self, name: str) -> AovImage:
        owner = self.aov_owner(name)
        if owner is None:
            raise KeyError(name)
        declared = owner.aovs[name]
        pixels = owner.instance.read_aov(declared.name, self.contexts[owner.name])
        if isinstance(pixels, AovImage):  # with header attributes of its own (Cryptomatte's)
            return AovImage(name, pixels.pixels, declared.channels, declared.precision, pixels.metadata)
        return AovImage(name, pixels, declared.channels, declared.precision)

    def release(self) -> None:
        for node in self.nodes:
            node.instance.release()
            if node.name in self.contexts:
                self.contexts[node.name].release()
        for tex in self._internal:
            tex.release()
        self._internal.clear()
        self.textures.clear()
        self.private.clear()
        self.contexts.clear()
