"""One render session: a stage (or a prepared Scene), one GL context, the scene's GPU upload,
the texture-file and program caches, what outlives a graph (persistent textures, shadow and
dome maps), and the graphs built on them: the session wires a pipeline once per graph, for
the scene's features, and hands the wiring to the frame graph. `usdrender render` and every
benchmark set up through here.

Nothing touches GL until the first upload, so a broken stage fails before a context exists."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import moderngl

    from usdrender.framegraph.graph import RenderGraph
    from usdrender.pipeline import Pipeline
    from usdrender.scene.features import SceneFeatures
    from usdrender.scene.types import Scene


class RenderSession:
    def __init__(self, ctx: moderngl.Context | None = None):
        from usdrender.scene.mesh_cache import StaticMeshCache
        from usdrender.scene.texture_files import TextureFiles

        self._ctx = ctx
        self._owns_ctx = ctx is None
        self.stage = None
        self.stage_path: str | None = None
        self.stage_key: tuple | None = None  # (path, load_payloads) of the open stage
        self.stage_opens = 0  # how many times a stage was opened (a sweep opens one once)
        self.scene: Scene | None = None
        self.scene_key: tuple | None = None  # what the uploaded scene was extracted with
        self.gpu_scene = None
        self.texture_files = TextureFiles()  # each texture file decoded once per session
        self.mesh_cache = StaticMeshCache()  # meshes that cannot vary, read once per composition
        self._composition = 0  # counts stage opens and variant selections (the cache's key)
        self._programs = None
        self._persistent = None
        self._ocio: dict[str, object] = {}  # OCIO GPU programs by processor cache ID
        self.graphs: list[RenderGraph] = []
        # keep a released graph for the next one to adopt (a sweep's variants: framegraph/reuse.py),
        # and with reuse_results skip the passes whose results stand from the render before
        self.reuse_graphs = False
        self.reuse_results = True
        self.graphs_built = 0
        self._parked = None

    # -- GL, made on first use ------------------------------------------------------------------
    @property
    def ctx(self) -> moderngl.Context:
        if self._ctx is None:
            from usdrender.gpu.context import create_context

            self._ctx = create_context()
        return self._ctx

    @property
    def programs(self):
        if self._programs is None:
            from usdrender.gpu.shaders import ProgramCache

            self._programs = ProgramCache(self.ctx)
        return self._programs

    @property
    def persistent(self):
        """Textures and Resource outputs kept across frames and graphs."""
        if self._persistent is None:
            from usdrender.framegraph.persistent import PersistentStore

            self._persistent = PersistentStore(self.ctx, self.programs)
        return self._persistent

    def ocio_program(self, processor):
        """OCIO's display transform as a GPU program, one per distinct transform per session."""
        from usdrender.gpu.ocio_gpu import OcioGpuProgram

        key = processor.getCacheID()
        if key not in self._ocio:
            self._ocio[key] = OcioGpuProgram(self.ctx, processor)
        return self._ocio[key]

    def kept_gl_objects(self) -> list:
        """GL objects the session keeps across graphs (compiled programs, OCIO programs, what
        the persistent store holds: shadow and dome maps, temporal history)."""
        kept = [p.mgl for p in (self._programs.linked() if self._programs else [])]
        for ocio in self._ocio.values():
            kept += [ocio.program.mgl, ocio.vao, *(tex for _, tex in ocio.textures)]
        if self._persistent is not None:
            kept += self._persistent.gl_objects()
        return kept

    @property
    def renderer(self) -> str:
        from usdrender.gpu.context import renderer_string

        return renderer_string(self.ctx)

    # -- the scene ---------------------------------------------------------------------------
    def open_stage(self, path: str, load_payloads: bool = True, variants=None):
        from usdrender.scene import open_stage
        from usdrender.usd_diagnostics import captured

        with captured():
            self.stage = open_stage(path, load_payloads, variants)
        self.stage_path, self.stage_key = path, (path, load_payloads)
        self.stage_opens += 1
        self._composition += 1
        return self.stage

    def select_variants(self, variants) -> object:
        """Variant selections on the open stage (in memory: the layers on disk are untouched)."""
        from usdrender.scene.extract import select_variants
        from usdrender.scene.materialx.files import attach_materialx
        from usdrender.usd_diagnostics import captured

        with captured():
            select_variants(self.stage, variants or [])
            attach_materialx(self.stage)  # a selected variant may reference .mtlx documents
        self._composition += 1
        return self.stage

    def extract(self, timecode, keep_static: bool = True, **options) -> Scene:
        """The stage at ``timecode`` as plain data (options: see scene.extract_scene);
        ``keep_static``: keep the meshes that cannot vary for the next extraction (a frame
        range, a sweep), at about 50 us a mesh for asking USD."""
        from usdrender.scene import extract_scene
        from usdrender.usd_diagnostics import captured

        self.mesh_cache.begin(self._composition)
        with captured():
            return extract_scene(self.stage, timecode, stage_path=self.stage_path,
                                 texture_files=self.texture_files,
                                 mesh_cache=self.mesh_cache if keep_static else None, **options)

    def upload(self, scene: Scene) -> list[str]:
        """Make ``scene`` the one on the GPU; returns the buffers that were (re)uploaded."""
        from usdrender.gpu.scene_buffers import GpuScene

        self.scene = scene
        if self.gpu_scene is None:
            self.gpu_scene = GpuScene(self.ctx, scene)
            return list(GpuScene.NAMES)
        return self.gpu_scene.update(scene)

    def precompile(self, pipeline: Pipeline) -> None:
        """Compile the pipeline's user shaders now, before a stage is opened, so that their
        errors come first (the context is made only if a pass has something to compile)."""
        from usdrender.errors import PassParamError
        from usdrender.passes.base import RenderPass

        for spec, instance in zip(pipeline.passes, pipeline.instances(), strict=True):
            if type(instance).precompile is not RenderPass.precompile:
                try:
                    instance.precompile(self.programs)
                except PassParamError as exc:
                    raise pipeline.located(spec, exc) from None

    # -- graphs -------------------------------------------------------------------------------
    def features(self, pipeline: Pipeline) -> SceneFeatures:
        """What the uploaded scene asks of ``pipeline``'s passes (a frame whose features differ
        from its graph's needs a new graph)."""
        from usdrender.scene.features import scene_features

        return scene_features(self.scene, pipeline.draws_transparent)

    def graph(self, pipeline: Pipeline, size: tuple[int, int], colour=None,
              aovs: list[str] | None = None) -> RenderGraph:
        """A graph of ``pipeline`` for the uploaded scene, culled to ``aovs`` (None: the
        pipeline's AOVs, beauty and display). The pipeline is wired here, once."""
        from usdrender.framegraph.graph import RenderGraph

        requested = list(pipeline.spec.aovs) + ["beauty", "display"] if aovs is None else list(aovs)
        wiring = pipeline.wire(self.features(pipeline), requested=requested)
        if self.reuse_graphs:  # adopted by a render asking for the same AOVs, however named
            graph = self._adopted(wiring, size, colour, requested)
        else:
            graph = RenderGraph(wiring, self, size, colour)
            self.graphs_built += 1
        self.graphs.append(graph)
        return graph

    def _adopted(self, wiring, size: tuple[int, int], colour, aovs) -> RenderGraph:
        """The parked graph when it can take ``wiring`` over, else a new reusable one."""
        from usdrender.framegraph.reuse import ReusableGraph

        parked, self._parked = self._parked, None
        if parked is not None:
            try:
                if parked.adopt(wiring, size, colour, aovs):
                    return parked
            except BaseException:
                parked.release()
                raise
            parked.release()
        self.graphs_built += 1
        return ReusableGraph(wiring, self, size, colour, aovs)

    def release_graph(self, graph: RenderGraph) -> None:
        if graph in self.graphs:
            self.graphs.remove(graph)
        if self.reuse_graphs and hasattr(graph, "adopt"):
            if self._parked is not None and self._parked is not graph:
                self._parked.release()
            self._parked = graph
            return
        graph.release()

    def close(self) -> None:
        for graph in self.graphs:
            graph.release()
        self.graphs.clear()
        if self._parked is not None:
            self._parked.release()
            self._parked = None
        for program in self._ocio.values():
            program.release()
        self._ocio.clear()
        if self._persistent is not None:
            self._persistent.release()
        if self._programs is not None:
            self._programs.release()
        if self.gpu_scene is not None:
            self.gpu_scene.release()
            self.gpu_scene = None
        self.texture_files.close()
        if self._ctx is not None and self._owns_ctx:
            self._ctx.release()
        self._ctx = None

    def __enter__(self) -> RenderSession:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
