"""What the stage's DomeLights cost the shading pass, for `usdrender bench frame`: the
shading pass run with the domes on and off, alternating on one context, so that both medians
see the same machine load (docs/benchmarks.md's target: dome lighting <= 0.3 x the lighting
pass). The prefilter, made once per render by the dome pass, is reported apart (``bake_ms``)."""

from __future__ import annotations

import statistics
import time

SHADING_PASSES = ("lighting", "forward")


def dome_cost(graph, frames: int) -> dict | None:
    """Median milliseconds of the shading pass with and without the domes; None when the
    scene has no emitting dome or the pipeline no shading pass. ``graph``: a RenderGraph that
    has run a frame. Only the shading pass is rerun (its inputs are the last frame's), so that
    more alternations fit the time of one frame and the machine's noise averages out."""
    node = next((n for n in graph.nodes if n.instance.type_name in SHADING_PASSES), None)
    if node is None or "dome" not in node.inputs:
        return None
    dome = graph.resource(node.inputs["dome"])
    if not dome.active:
        return None
    shading, io = node.instance, graph.contexts[node.name]
    ctx = graph.ctx
    ctx.viewport = (0, 0, *graph.size)
    on, off = [], []
    try:
        for _ in range(max(2 * frames, 6)):
            for enabled, runs in ((True, on), (False, off)):
                dome.enabled = enabled
                ctx.finish()
                start = time.perf_counter()
                shading.execute(io)
                ctx.finish()
                runs.append((time.perf_counter() - start) * 1000.0)
    finally:
        dome.enabled = True
    graph.execute()  # leave every target as a full frame with the domes made them
    with_domes, without = statistics.median(on), statistics.median(off)
    return {
        "pass": node.name,
        "runs": len(on),
        "with_domes_ms": with_domes,
        "without_domes_ms": without,
        "dome_ms": with_domes - without,
        "dome_ratio": (with_domes - without) / with_domes if with_domes > 0 else None,
        # the fastest run of each: the least disturbed by other work on a shared machine
        "fastest_ratio": (min(on) - min(off)) / min(on) if min(on) > 0 else None,
        "bake_ms": dome.stats.get("bake_ms"),
        "environment": dome.stats.get("environment"),
        "prefiltered": dome.stats.get("prefiltered"),
    }


def describe(cost: dict) -> str:
    return (f"domes: {cost['dome_ms']:.1f} ms of the {cost['pass']} pass's {cost['with_domes_ms']:.1f} "
            f"(without them {cost['without_domes_ms']:.1f}) = {cost['dome_ratio']:.2f} x "
            f"(fastest runs: {cost['fastest_ratio']:.2f} x, {cost['runs']} runs each); "
            f"prefilter once per render {cost['bake_ms']:.0f} ms "
            f"({cost['environment'][0]}x{cost['environment'][1]} environment)")
