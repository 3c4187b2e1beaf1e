"""What untaken texture branches cost the G-buffer pass, for `usdrender bench frame`: the pass
run with its material program variants (the default), with every material drawn by the
constant variant (its texture code compiled out: the floor), and with the one dynamic program
that chose each input's texture branch per draw (the code before variants), alternating on one
context so that all three medians see the same machine load. Target: variants <= 1.1 x the
floor on a scene of constant materials (docs/benchmarks.md)."""

from __future__ import annotations

import statistics
import time

from usdrender.gpu.material_variants import CONSTANT
from usdrender.passes.common.material_programs import DYNAMIC

MODES = {"variants": None, "compiled_out": CONSTANT, "dynamic": DYNAMIC}


def texture_code_cost(graph, frames: int) -> dict | None:
    """Median milliseconds of the G-buffer pass in each mode; None without a G-buffer pass.
    ``graph``: a RenderGraph that has run a frame."""
    node = next((n for n in graph.nodes if n.instance.type_name == "gbuffer"), None)
    if node is None:
        return None
    gbuffer, io = node.instance, graph.contexts[node.name]
    ctx = graph.ctx
    ctx.viewport = (0, 0, *graph.size)
    times: dict[str, list[float]] = {mode: [] for mode in MODES}
    try:
        for override in MODES.values():  # compile each outside the timed runs
            gbuffer.programs.override = override
            gbuffer.execute(io)
        for _ in range(max(2 * frames, 6)):
            for mode, override in MODES.items():
                gbuffer.programs.override = override
                ctx.finish()
                start = time.perf_counter()
                gbuffer.execute(io)
                ctx.finish()
                times[mode].append((time.perf_counter() - start) * 1000.0)
    finally:
        gbuffer.programs.override = None
    graph.execute()  # leave every target as the default frame made it
    ms = {mode: statistics.median(runs) for mode, runs in times.items()}
    floor = ms["compiled_out"]
    scene = graph.gpu_scene
    return {
        "runs": len(times["variants"]),
        **{f"{mode}_ms": value for mode, value in ms.items()},
        "variants_ratio": ms["variants"] / floor if floor > 0 else None,
        "dynamic_ratio": ms["dynamic"] / floor if floor > 0 else None,
        "materials": len(scene.scene.materials),
        "variants": [v.label for v in scene.variants_drawn(opaque_only=True)],
    }


def describe(cost: dict) -> str:
    return (f"G-buffer pass: variants {cost['variants_ms']:.1f} ms = {cost['variants_ratio']:.2f} x "
            f"texture code compiled out ({cost['compiled_out_ms']:.1f} ms); one dynamic program "
            f"{cost['dynamic_ms']:.1f} ms = {cost['dynamic_ratio']:.2f} x ({cost['runs']} runs each; "
            f"{cost['materials']} materials, variants: {'; '.join(cost['variants'])})")
