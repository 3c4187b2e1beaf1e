"""One pass timed against the scene's draw on one graph that asks for extra AOVs, for the
benchmarks of AOVs that cost only when requested (`bench frame --ids`, `--motion`): both passes
run alternately, so that both medians see the same machine load."""

from __future__ import annotations

import statistics
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

REFERENCE_PASSES = ("gbuffer", "forward")  # what a pass is compared with: the scene's draw


def timed_ms(run) -> float:
    start = time.perf_counter()
    run()
    return (time.perf_counter() - start) * 1000.0


def alternating_ms(graph, nodes: list, frames: int) -> dict[str, list[float]]:
    """Each node's pass run on its own, the nodes in turn, max(2 frames, 6) times each: both
    medians then see the same machine load (this machine's load moves by 30 %)."""
    ctx = graph.ctx
    timed = {node.name: [] for node in nodes}
    for _ in range(max(2 * frames, 6)):
        for node in nodes:
            ctx.viewport = (0, 0, *graph.size)
            ctx.finish()
            timed[node.name].append(timed_ms(lambda node=node: (
                node.instance.execute(graph.contexts[node.name]), ctx.finish())))
    return timed


@dataclass
class Alternation:
    graph: object
    node: object  # the pass whose cost is measured
    reference: object  # the scene's draw it is compared with
    timed: dict[str, list[float]]

    def figures(self, label: str, base_passes: dict[str, float]) -> dict:
        """The shared part of the JSON: medians, their ratio, the fastest runs' ratio, and what
        the pass cost in the graph that did not ask for its AOVs (``base_passes``)."""
        mine, theirs = self.timed[self.node.name], self.timed[self.reference.name]
        ms, reference_ms = statistics.median(mine), statistics.median(theirs)
        return {
            "reference_pass": self.reference.name,
            "runs": len(mine),
            f"{label}_pass_ms": ms,
            "reference_pass_ms": reference_ms,
            f"{label}_ratio": ms / reference_ms if reference_ms > 0 else None,
            "fastest_ratio": min(mine) / min(theirs),
            "not_requested_ms": base_passes.get(self.node.name, 0.0),
            "culled_when_not_requested": self.node.name not in base_passes,
        }


@contextmanager
def alternation(timing, pipeline, extra_aovs, pass_type: str, frames: int) -> Iterator[Alternation | None]:
    """The pipeline's graph asking for ``extra_aovs`` too, warmed, with ``pass_type`` and the
    scene's draw timed alternately; None when the pipeline has no such pass."""
    graph = timing.graph(pipeline, aovs=[*pipeline.spec.aovs, "beauty", "display", *extra_aovs])
    try:
        nodes = {n.instance.type_name: n for n in graph.nodes if not n.culled}
        reference = next((nodes[t] for t in REFERENCE_PASSES if t in nodes), None)
        if pass_type not in nodes or reference is None:
            yield None
            return
        timing.warm(graph)
        node = nodes[pass_type]
        yield Alternation(graph, node, reference, alternating_ms(graph, [node, reference], frames))
    finally:
        timing.release(graph)
