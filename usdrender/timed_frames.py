"""Render one scene N times and time each pass: the set-up that `usdrender bench frame`,
`bench scene`, `bench lights`, `usdrender warmup` and the frame renderer of every render share
(open a stage on a session, extract it at its default time, upload it, build a pipeline's graph
with the pipeline's own colour transform and the scene's camera, run frames), written once so
that they cannot drift apart (a colour transform made as if every pipeline tone mapped, for
one).

    with RenderSession() as session:
        frames = TimedFrames(session)
        frames.load(stage)                  # open, extract, upload: frames.ms has their times
        graph = frames.graph(pipeline)      # at the pipeline's render size (resolution x ssaa)
        runs = frames.run(graph, 5)         # a warm-up frame, then 5 timed: {pass name: ms} each
        frames.release(graph)

It is a command-layer module beside warmup.py, not part of usdrender/bench/: warmup is a
command, not a benchmark, and nothing outside usdrender/bench/ and cli.py imports the bench
package. A render's FrameRenderer (frame_renderer.py) extracts its scenes itself (variants,
framing over a range, scenes reused between a sweep's variants) and takes the colour transform,
the graph, the camera and the timed run from here."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from usdrender.framegraph.graph import RenderGraph
    from usdrender.pipeline import Pipeline
    from usdrender.scene.camera import CameraData
    from usdrender.scene.types import Scene
    from usdrender.session import RenderSession


class TimedFrames:
    """One scene on one session, and the graphs of pipelines on it, timed frame by frame."""

    def __init__(self, session: RenderSession):
        self.session = session
        self.scene: Scene | None = None
        # milliseconds of the last open ("stage_open", "extract") and upload ("upload")
        self.ms: dict[str, float] = {}
        self._colour: dict[int, object] = {}

    # -- the scene ------------------------------------------------------------------------------
    def open(self, stage: str, keep_static: bool = True) -> Scene:
        """Open ``stage`` on the session and extract it at its default time (not uploaded yet:
        see upload). ``keep_static``: see RenderSession.extract (False: as a single frame)."""
        from usdrender.scene import resolve_time

        start = time.perf_counter()
        usd = self.session.open_stage(stage)
        opened = time.perf_counter()
        self.scene = self.session.extract(resolve_time(usd, None), keep_static=keep_static)
        self.ms["stage_open"] = (opened - start) * 1000.0
        self.ms["extract"] = (time.perf_counter() - opened) * 1000.0
        return self.scene

    def upload(self, scene: Scene | None = None) -> Scene:
        """Put ``scene`` (by default the one open extracted; a benchmark may generate its own)
        on the GPU; its time, until GL has finished, in ms["upload"]."""
        self.scene = scene if scene is not None else self.scene
        start = time.perf_counter()
        self.session.upload(self.scene)
        self.session.ctx.finish()
        self.ms["upload"] = (time.perf_counter() - start) * 1000.0
        return self.scene

    def load(self, stage: str, keep_static: bool = True) -> Scene:
        """open, then upload."""
        self.open(stage, keep_static)
        return self.upload()

    # -- graphs ---------------------------------------------------------------------------------
    def colour(self, pipeline: Pipeline):
        """The pipeline's own colour transform (its config, display and view, picked for
        whether it tone maps itself), one per pipeline."""
        from usdrender.output.colour import ColourManager

        if id(pipeline) not in self._colour:
            self._colour[id(pipeline)] = (pipeline, ColourManager(pipeline.spec.colour,
                                                                  tone_mapped=pipeline.tone_maps))
        return self._colour[id(pipeline)][1]

    def camera(self, size: tuple[int, int], pixel_aspect: float = 1.0,
               conform: str = "expandAperture", scene: Scene | None = None) -> CameraData:
        """The camera of ``scene`` (by default the one loaded) for a frame of ``size``."""
        from usdrender.scene.camera import camera_data

        return camera_data(scene if scene is not None else self.scene, *size, pixel_aspect, conform)

    def graph(self, pipeline: Pipeline, size: tuple[int, int] | None = None,
              aovs: list[str] | None = None, colour: bool = True,
              scene: Scene | None = None) -> RenderGraph:
        """``pipeline``'s graph for the uploaded scene, at ``size`` (by default the pipeline's
        render size, its resolution times its ssaa), with the camera of ``scene`` (by default
        the one loaded); ``aovs``: see RenderSession.graph. ``colour``: False for a graph that
        ends before the display transform (a benchmark's lighting pass alone)."""
        if size is None:
            size = tuple(side * pipeline.spec.ssaa for side in pipeline.spec.resolution)
        graph = self.session.graph(pipeline, size, self.colour(pipeline) if colour else None, aovs)
        graph.camera = self.camera(size, scene=scene)
        return graph

    def release(self, graph: RenderGraph) -> None:
        self.session.release_graph(graph)

    # -- frames ---------------------------------------------------------------------------------
    @staticmethod
    def warm(graph: RenderGraph) -> float:
        """One untimed frame (shader compilation, first-touch allocation); its seconds."""
        start = time.perf_counter()
        graph.execute()
        return time.perf_counter() - start

    @staticmethod
    def timed(graph: RenderGraph, frames: int, before: Callable[[], object] | None = None,
              after: Callable[[], object] | None = None) -> list[dict[str, float]]:
        """``frames`` frames, each pass's milliseconds in each (RenderGraph.execute); ``before``
        and ``after`` run around every frame, untimed (e.g. making the shadow maps stale, as a
        moving camera would, or timing a reference beside each frame)."""
        runs = []
        for _ in range(frames):
            if before is not None:
                before()
            runs.append(graph.execute())
            if after is not None:
                after()
        return runs

    def run(self, graph: RenderGraph, frames: int, before: Callable[[], object] | None = None,
            after: Callable[[], object] | None = None) -> list[dict[str, float]]:
        """A warm-up frame, then ``frames`` timed ones (see timed)."""
        self.warm(graph)
        return self.timed(graph, frames, before, after)
