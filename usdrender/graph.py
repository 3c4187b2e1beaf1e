"""The render graph: a pipeline's pass instances on one session, wired for the scene, culled to
what the requested AOVs need, with every declared texture allocated (and counted by the memory
check), set up once, run once per frame, timed per pass, and released as a whole."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import moderngl

from usdrender.gpu.draw import allocate
from usdrender.gpu.pass_context import PassContext
from usdrender.passes.base import AovImage, AovSpec, SceneFeatures, TextureFormat
from usdrender.pipeline import Pipeline
from usdrender.pipeline.wiring import Node, resource_key

if TYPE_CHECKING:
    from usdrender.session import RenderSession


def scene_features(scene) -> SceneFeatures:
    from usdrender.passes.gbuffer import needs_extended

    enabled = scene.lights.shadow_enable
    return SceneFeatures(extended_gbuffer=needs_extended(scene),
                         casting_lights=enabled is not None and bool((enabled > 0.0).any()))


class PersistentTextures:
    """Textures that outlive a graph (shadow maps, a prefiltered dome, temporal history):
    kept per (pass instance, name) while their format and size stay the same."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self._store: dict[tuple[str, str], tuple[TextureFormat, tuple[int, int], moderngl.Texture]] = {}

    def get(self, key: tuple[str, str], fmt: TextureFormat,
            frame_size: tuple[int, int]) -> tuple[moderngl.Texture, bool]:
        """The texture and whether it is new (its contents undefined)."""
        held = self._store.get(key)
        if held and held[0] == fmt and held[1] == frame_size:
            return held[2], False
        if held:
            held[2].release()
        tex = allocate(self.ctx, fmt, frame_size)
        self._store[key] = (fmt, frame_size, tex)
        return tex, True

    def release(self) -> None:
        for _, _, tex in self._store.values():
            tex.release()
        self._store.clear()


class RenderGraph:
    def __init__(self, pipeline: Pipeline, session: RenderSession, size: tuple[int, int],
                 colour=None, aovs: list[str] | None = None):
        """``aovs``: the AOVs that will be read (None: the pipeline's, beauty and display);
        passes nothing needs for them are culled."""
        self.pipeline, self.session = pipeline, session
        self.ctx, self.programs = session.ctx, session.programs
        self.gpu_scene = session.gpu_scene
        self.size, self.colour = size, colour
        self.camera = None  # set per frame (RenderSession.set_camera)
        self.stats: dict = {}
        self.features = scene_features(self.gpu_scene.scene)
        requested = list(pipeline.spec.aovs) + ["beauty", "display"] if aovs is None else list(aovs)
        self.wiring = pipeline.wire(self.features, requested=requested)
        self.nodes: list[Node] = self.wiring.live()
        self.textures: dict[str, moderngl.Texture] = {}
        self.private: dict[tuple[str, str], moderngl.Texture] = {}
        self._internal: list[moderngl.Texture] = []
        self.fresh: set[tuple[str, str]] = set()
        self.contexts: dict[str, PassContext] = {}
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
                tex = allocate(self.ctx, out.format, self.size)
                self.textures[resource_key(node.name, out.name)] = tex
                self._internal.append(tex)
            for name, fmt in refl.internal.items():
                tex = allocate(self.ctx, fmt, self.size)
                self.private[(node.name, name)] = tex
                self._internal.append(tex)
            for name, fmt in refl.persistent.items():
                tex, new = self.session.persistent.get((node.name, name), fmt, self.size)
                self.private[(node.name, name)] = tex
                if new:
                    self.fresh.add((node.name, name))

    def _setup_node(self, node: Node) -> None:
        self.contexts[node.name] = PassContext(self, node)
        node.instance.setup(self.contexts[node.name])

    def _run_node(self, node: Node) -> float:
        """Execute one live pass; its milliseconds, wall time bracketed by ctx.finish()."""
        self.ctx.finish()
        start = time.perf_counter()
        node.instance.execute(self.contexts[node.name])
        self.ctx.finish()
        return (time.perf_counter() - start) * 1000.0

    @property
    def passes(self):
        """The live pass instances, in order."""
        return [n.instance for n in self.nodes]

    def instance(self, name: str):
        return next(n.instance for n in self.nodes if n.name == name)

    def execute(self) -> dict[str, float]:
        """Run every live pass once; milliseconds per pass instance, wall time bracketed by
        ctx.finish() (GL timer queries are unusable on llvmpipe)."""
        self.ctx.viewport = (0, 0, *self.size)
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
