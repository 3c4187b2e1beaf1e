"""What the stage's DomeLights cost the shading pass, for `usdrender bench frame`: the
shading pass run with the domes on and off, alternating on one context, so that both medians
see the same machine load (docs/benchmarks.md's target: dome lighting <= 0.3 x the lighting
pass). The prefilter, made once per render by the dome pass, is reported apart (``bake_ms``)."""

from __future__ import annotations

import statistics
import time

SHADING_PASSES = ("lighting", "forward")


def alternate(graph, node, switch, frames: int) -> tuple[list[float], list[float]]:
    """Milliseconds of the shading pass ``node`` rerun with ``switch.enabled`` on and off in
    turn (on one context, so both see the same machine load); every target is left as a full
    frame with it on."""
    shading, io = node.instance, graph.contexts[node.name]
    ctx = graph.ctx
    ctx.viewport = (0, 0, *graph.size)
    on, off = [], []
    try:
        for _ in range(max(2 * frames, 6)):
            for enabled, runs in ((True, on), (False, off)):
                switch.enabled = enabled
                ctx.finish()
                start = time.perf_counter()
                shading.execute(io)
                ctx.finish()
                runs.append((time.perf_counter() - start) * 1000.0)
    finally:
        switch.enabled = True
    graph.execute()
    return on, off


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
    on, off = alternate(graph, node, dome, frames)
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


def switched_cost(graph, runs: list[dict], frames: int, port: str, switch) -> dict:
    """What a feature read through the shading pass's ``port`` costs: its maps (the pass
    feeding ``port``, its median over ``runs``, the timed frames, which made them anew each)
    plus the shading pass's extra work, the pass rerun with ``switch`` (the port's resource) on
    and off, alternating; as a ratio to the G-buffer pass."""
    node = next(n for n in graph.nodes if n.instance.type_name in SHADING_PASSES)
    maps_pass = next(n.name for n in graph.nodes if n.instance.type_name == port)
    maps_ms = statistics.median(r[maps_pass] for r in runs)
    on, off = alternate(graph, node, switch, frames)
    gbuffer = next((n.name for n in graph.nodes if n.instance.type_name == "gbuffer"), None)
    gbuffer_ms = statistics.median(r[gbuffer] for r in runs) if gbuffer else None
    shading_ms = statistics.median(on) - statistics.median(off)
    total = maps_ms + shading_ms
    return {"pass": node.name, "runs": len(on), "maps_ms": maps_ms,
            "with_ms": statistics.median(on), "without_ms": statistics.median(off),
            "shading_ms": shading_ms, "fastest_shading_ms": min(on) - min(off),
            "total_ms": total, "gbuffer_ms": gbuffer_ms,
            "gbuffer_ratio": total / gbuffer_ms if gbuffer_ms else None}


def resolved_at(graph, node) -> str:
    """Where the shading pass ``node``'s dome visibility is resolved: its dome_occlusion
    pass's resolution, else per pixel (full)."""
    resolved = node.inputs.get("dome_occlusion")
    return graph.instance(resolved.split(".")[0]).params.resolution if resolved else "full"


def occlusion_cost(graph, runs: list[dict], frames: int) -> dict | None:
    """What the domes' occlusion costs (docs/lights.md, DomeLight "Occlusion"): the visibility
    maps (the dome_visibility pass's median over ``runs``, the timed frames, which made them
    anew each), the dome_occlusion pass resolving them at a reduced resolution where there is
    one, plus the shading pass's extra work (the per-pixel lookups, or the upsample), measured
    as dome_cost measures the domes: the shading pass rerun with the occlusion on and off,
    alternating. As ratios to the G-buffer pass (the issue's target: occlusion and indirect
    light <= 1.0 x the G-buffer), with the maps (a moving camera or scene) and without them (a
    still one keeps its maps). None when the pipeline's shading pass reads no visibility maps."""
    node = next((n for n in graph.nodes if n.instance.type_name in SHADING_PASSES), None)
    if node is None or not node.inputs.get("dome_visibility"):
        return None
    visibility = graph.resource(node.inputs["dome_visibility"])
    if not visibility.count:
        return None

    cost = switched_cost(graph, runs, frames, "dome_visibility", visibility)
    resolver = next((n.name for n in graph.nodes if n.instance.type_name == "dome_occlusion"), None)
    resolve_ms = statistics.median(r[resolver] for r in runs) if resolver in runs[0] else None
    gbuffer_ms = cost["gbuffer_ms"]
    still = (resolve_ms or 0.0) + cost["shading_ms"]
    total = cost["maps_ms"] + still
    return {
        "pass": node.name,
        "directions": visibility.count,
        "size": visibility.stats.get("size"),
        "resolved_at": resolved_at(graph, node),
        "runs": cost["runs"],
        "maps_ms": cost["maps_ms"],
        "resolve_ms": resolve_ms,
        "with_occlusion_ms": cost["with_ms"],
        "without_occlusion_ms": cost["without_ms"],
        "shading_ms": cost["shading_ms"],
        "fastest_shading_ms": cost["fastest_shading_ms"],
        "occlusion_ms": total,
        "still_ms": still,
        "gbuffer_ms": gbuffer_ms,
        "gbuffer_ratio": total / gbuffer_ms if gbuffer_ms else None,
        "still_ratio": still / gbuffer_ms if gbuffer_ms else None,
    }


def describe_occlusion(cost: dict) -> str:
    ratio = (f" = {cost['gbuffer_ratio']:.2f} x the gbuffer pass's {cost['gbuffer_ms']:.1f} ms"
             f" ({cost['still_ratio']:.2f} x with the maps kept)"
             if cost["gbuffer_ratio"] is not None else "")
    resolve = f", resolve {cost['resolve_ms']:.1f} ms" if cost["resolve_ms"] is not None else ""
    return (f"dome occlusion ({cost['directions']} directions, {cost['size']}^2 maps, resolved at "
            f"{cost['resolved_at']} resolution): {cost['occlusion_ms']:.1f} ms{ratio} (maps "
            f"{cost['maps_ms']:.1f} ms{resolve}, {cost['pass']} {cost['with_occlusion_ms']:.1f} ms "
            f"with, {cost['without_occlusion_ms']:.1f} without; fastest runs "
            f"{cost['fastest_shading_ms']:.1f} ms, {cost['runs']} runs each)")
