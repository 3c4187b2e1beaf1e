"""A render graph kept from one render to the next on one session (a sweep's variants), so
that only what changed runs again.

When the next render's wiring has the same shape (the same pass instances and types,
ports, texture formats, culling and AOVs, at the same size, on the same uploaded scene), the
graph adopts it instead of being rebuilt: a pass whose parameters (and wired inputs) are
unchanged keeps its instance, its set-up GL objects and its textures; a pass whose parameters
changed gets its new instance, set up afresh on the same textures, and so does an unchanged
pass once it has to run again (so that every pass that runs was set up for the render, as in a
graph built for it: an instance may count its runs, as a user pass's u_frame does).

At execute time (unless the session's ``reuse_results`` is off: then every pass runs) a pass
runs again when it is new, when a pass it reads ran again and changed its outputs (a pass
keeping Resource outputs, such as shadow maps, says whether it did), when it keeps persistent
textures (history), or when the frame itself changed (camera, scene).
Every other pass is skipped, and its outputs, AOVs read back, stats and NaN count are those of its
last run: what running it again would give, since a pass is a deterministic function of its
parameters, inputs, scene and camera."""

from __future__ import annotations

import numpy as np

from usdrender.framegraph.graph import GraphHost, RenderGraph
from usdrender.framegraph.wiring import Node, Wiring
from usdrender.passes.base import AovImage


def wiring_shape(wiring: Wiring) -> list[tuple]:
    """What two wirings must share for one graph's textures to serve both: per pass instance
    its name, type, whether it is culled, its wired inputs, its declared ports and textures
    (formats included) and the AOVs it offers."""
    return [(n.name, type(n.instance), n.culled, n.inputs, n.reflection, n.aovs)
            for n in wiring.nodes]


def same_instance(a, b) -> bool:
    """Two pass instances that render the same: one type, name, parameters and wiring."""
    return type(a) is type(b) and a.name == b.name and a.params == b.params and a.wired == b.wired


def _frame_key(graph: RenderGraph) -> tuple:
    """What every pass reads besides its parameters and inputs."""
    cam = graph.camera
    camera = None if cam is None else tuple(
        np.asarray(v).tobytes() if isinstance(v, np.ndarray) else v for v in vars(cam).values())
    return (id(graph.gpu_scene), id(graph.gpu_scene.scene), camera, graph.size)


def _keeps_history(node: Node) -> bool:
    """A pass with persistent textures (temporal history) runs every frame. Resource outputs
    (shadow and dome maps) are a function of the pass's parameters, scene and camera like any
    output, so their passes are skipped by the same rule as the others."""
    return bool(node.reflection.persistent)


class ReusableGraph(RenderGraph):
    def __init__(self, wiring: Wiring, host: GraphHost, size: tuple[int, int], colour=None,
                 aovs: list[str] | None = None):
        """``aovs``: the AOVs the wiring was culled for (None: the pipeline's own), which a
        render adopting this graph must ask for too."""
        # what each pass put in stats when it was set up and when it last ran
        self._setup_stats: dict[str, dict] = {}
        self._run_stats: dict[str, dict] = {}
        self._node_nonfinite: dict[str, int] = {}  # NaN writes of each pass's last run
        self._aov_cache: dict[str, tuple[str, AovImage]] = {}  # AOV -> (owner, image read back)
        self._valid: set[str] = set()  # passes whose outputs hold their current result
        # the render's own (not yet set up) node for each kept pass: swapped in if it runs
        self._standby: dict[str, Node] = {}
        self._frame: tuple | None = None
        self._requested = aovs
        self.reused: list[str] = []  # the passes the last execute() skipped
        self.adoptions = 0  # how many renders adopted this graph instead of building one
        super().__init__(wiring, host, size, colour)
        self._scene = self.gpu_scene.scene  # kept, so that `is` compares the scene adopted on
        self.stats = {}

    # -- adopting the next render's pipeline ---------------------------------------------------
    def adopt(self, wiring: Wiring, size: tuple[int, int], colour=None,
              aovs: list[str] | None = None) -> bool:
        """Take over ``wiring`` when it has this graph's shape (else False, and nothing
        changed): changed pass instances are set up afresh on the same textures."""
        if size != self.size or aovs != self._requested or self.gpu_scene is not self.host.gpu_scene \
                or self.gpu_scene.scene is not self._scene or wiring.features != self.features:
            return False
        if wiring_shape(wiring) != wiring_shape(self.wiring):
            return False
        # the colour settings reach passes through their set-up (OCIO programs): all anew
        same_colour = _describe(colour) == _describe(self.colour)
        self.colour = colour
        self._standby = {}
        for old, new in zip(list(self.wiring.nodes), wiring.nodes, strict=True):
            if old.culled:
                continue
            if same_colour and same_instance(old.instance, new.instance):
                self._standby[old.name] = new
            else:
                self._replace(old, new)
        self.nodes = self.wiring.live()
        self.adoptions += 1
        return True

    def _replace(self, old: Node, new: Node) -> None:
        """``new`` (same name and place) set up in ``old``'s stead, on its textures."""
        self._forget(old.name)
        old.instance.release()
        self.contexts.pop(old.name).release()
        self.wiring.nodes[old.index] = new
        self._setup_node(new)

    def _forget(self, name: str) -> None:
        """A pass's results no longer stand (it runs again or was replaced)."""
        self._valid.discard(name)
        self._node_nonfinite.pop(name, None)
        self._run_stats.pop(name, None)
        for aov in [a for a, (owner, _) in self._aov_cache.items() if owner == name]:
            del self._aov_cache[aov]

    def _setup_node(self, node: Node) -> None:
        self.stats = self._setup_stats[node.name] = {}
        super()._setup_node(node)

    # -- running what changed ------------------------------------------------------------------
    def execute(self) -> dict[str, float]:
        """Run the passes whose results do not stand; milliseconds of those that ran."""
        frame = _frame_key(self)
        if frame != self._frame:
            for node in self.nodes:
                self._forget(node.name)
            self._frame = frame
        timings: dict[str, float] = {}
        ran: set[str] = set()
        self.reused = []
        skip = self.host.reuse_results
        for position, node in enumerate(list(self.nodes)):
            producers = {key.rpartition(".")[0] for key in node.inputs.values()}
            if skip and node.name in self._valid and not _keeps_history(node) and not producers & ran:
                self.reused.append(node.name)
                continue
            # a pass that runs is the render's own instance, set up for it and run once, as in
            # a graph built for the render (an instance may count its runs: glsl's u_frame)
            if node.name in self._standby:
                fresh = self._standby.pop(node.name)
                self._replace(node, fresh)
                node = self.nodes[position] = fresh
            self._forget(node.name)
            self.ctx.viewport = (0, 0, *self.size)
            self.stats = self._run_stats[node.name] = {}
            timings[node.name] = self._run_node(node)
            self._node_nonfinite[node.name] = self.gpu_scene.nonfinite.take()
            self._valid.add(node.name)
            if self.contexts[node.name].changed:
                ran.add(node.name)
        self.fresh.clear()
        self._standby.clear()  # a later frame of this render runs the instances it has
        # the frame's stats as a graph built for it would hold them: set-up, then runs, in order
        self.stats = {}
        for part in (self._setup_stats, self._run_stats):
            for node in self.nodes:
                self.stats.update(part.get(node.name, {}))
        self.counted_nonfinite = sum(self._node_nonfinite.get(n.name, 0) for n in self.nodes)
        return timings

    def read_aov(self, name: str) -> AovImage:
        """The AOV read back; a skipped pass's from its last run (the same pixel array, so a
        writer can tell the file is unchanged)."""
        cached = self._aov_cache.get(name)
        if cached is not None:
            return cached[1]
        image = super().read_aov(name)
        self._aov_cache[name] = (self.aov_owner(name).name, image)
        return image


def _describe(colour) -> dict | None:
    return None if colour is None else colour.describe()
