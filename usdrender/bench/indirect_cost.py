"""What one bounce of indirect light costs (docs/lights.md, "Indirect light"), for `usdrender
bench frame`: the reflective shadow maps (the indirect_maps pass's median over the timed frames,
which made them anew each) plus the shading pass's gather and upsample, measured as the domes'
occlusion is: the shading pass rerun with the indirect light on and off, alternating. As a
ratio to the G-buffer pass (the issue's target: occlusion and indirect light together <= 1.0 x
the G-buffer pass)."""

from __future__ import annotations

import statistics
import time

from usdrender.bench.dome_cost import SHADING_PASSES, switched_cost


def indirect_cost(graph, runs: list[dict], frames: int) -> dict | None:
    """None when the pipeline's shading pass reads no virtual point lights (indirect off, or
    no light casts)."""
    node = next((n for n in graph.nodes if n.instance.type_name in SHADING_PASSES), None)
    if node is None or not node.inputs.get("indirect_maps"):
        return None
    vpls = graph.resource(node.inputs["indirect_maps"])
    if not vpls.count:
        return None
    cost = switched_cost(graph, runs, frames, "indirect_maps", vpls)
    gather_ms = gather_time(graph, node, max(2 * frames, 6))
    return {
        "pass": cost["pass"],
        "vpls": vpls.count,
        "views": vpls.stats.get("views"),
        # of the VPLs, the surfels' (the later bounces and the domes'), and the sky's maps
        "surfel_vpls": vpls.stats.get("surfel_vpls", 0),
        "sky_views": vpls.stats.get("sky_views", 0),
        "scale": node.instance.params.indirect.scale,
        "runs": cost["runs"],
        "maps_ms": cost["maps_ms"],
        "with_indirect_ms": cost["with_ms"],
        "without_indirect_ms": cost["without_ms"],
        "shading_ms": cost["shading_ms"],
        "fastest_shading_ms": cost["fastest_shading_ms"],
        "indirect_ms": cost["total_ms"],
        "gbuffer_ms": cost["gbuffer_ms"],
        "gbuffer_ratio": cost["gbuffer_ratio"],
        # the gather draw alone (the lighting pass's reduced-resolution one), rerun: the
        # alternation's difference drowns in a loaded machine's noise, this does not
        "gather_ms": gather_ms,
        "maps_and_gather_gbuffer_ratio": (cost["maps_ms"] + gather_ms) / cost["gbuffer_ms"]
        if gather_ms is not None and cost["gbuffer_ms"] else None,
    }


def gather_time(graph, node, runs: int) -> float | None:
    """Median milliseconds of the lighting pass's gather draw rerun alone on the last frame's
    inputs (None for a pass without one: forward gathers inside its draw)."""
    gather = getattr(node.instance, "gather_indirect", None)
    io, ctx = graph.contexts[node.name], graph.ctx
    times = []
    for _ in range(runs if gather else 0):
        ctx.finish()
        start = time.perf_counter()
        if not gather(io):
            return None
        ctx.finish()
        times.append((time.perf_counter() - start) * 1000.0)
    ctx.viewport = (0, 0, *graph.size)
    return statistics.median(times) if times else None


def with_occlusion(indirect: dict | None, occlusion: dict | None) -> float | None:
    """The target's figure: occlusion and indirect light together over the G-buffer pass."""
    parts = [c for c in (indirect, occlusion) if c and c.get("gbuffer_ms")]
    if not parts:
        return None
    return sum(c.get("indirect_ms", c.get("occlusion_ms", 0.0)) for c in parts) / parts[0]["gbuffer_ms"]


def describe_indirect(cost: dict, together: float | None) -> str:
    ratio = (f" = {cost['gbuffer_ratio']:.2f} x the gbuffer pass's {cost['gbuffer_ms']:.1f} ms"
             if cost["gbuffer_ratio"] is not None else "")
    both = f"; with the dome occlusion {together:.2f} x" if together is not None else ""
    gather = ""
    if cost.get("gather_ms") is not None:
        gather = (f"; the gather alone {cost['gather_ms']:.1f} ms, with the maps "
                  f"{cost['maps_and_gather_gbuffer_ratio']:.2f} x")
    surfels = (f", {cost['surfel_vpls']} of them surfels, {cost['sky_views']} sky maps"
               if cost.get("surfel_vpls") else "")
    return (f"indirect light ({cost['vpls']} VPLs from {cost['views']} maps{surfels}, gathered at "
            f"1/{cost['scale']}): {cost['indirect_ms']:.1f} ms{ratio} (maps {cost['maps_ms']:.1f} ms, "
            f"{cost['pass']} {cost['with_indirect_ms']:.1f} ms with, {cost['without_indirect_ms']:.1f} "
            f"without; fastest runs {cost['fastest_shading_ms']:.1f} ms, {cost['runs']} runs "
            f"each){gather}{both}")
