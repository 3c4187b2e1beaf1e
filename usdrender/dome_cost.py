"""What the stage's DomeLights cost the shading pass, for `usdrender bench frame`: the same
graph run with the domes on and off, alternating frame by frame on one context, so that both
medians see the same machine load (the issue's target: dome lighting <= 0.3 x the lighting
pass). The prefilter, made once per render, is reported apart (``bake_ms``)."""

from __future__ import annotations

import statistics

SHADING_PASSES = ("lighting", "forward")


def dome_cost(graph, dome, frames: int) -> dict | None:
    """Median milliseconds of the shading pass with and without the domes; None when the
    scene has no emitting dome or the pipeline no shading pass. ``dome``: the GpuScene's
    DomeLighting."""
    if not dome.active:
        return None
    on, off = [], []
    try:
        for _ in range(frames):
            for enabled, runs in ((True, on), (False, off)):
                dome.enabled = enabled
                runs.append(graph.execute())
    finally:
        dome.enabled = True
    name = next((n for n in SHADING_PASSES if n in on[0]), None)
    if name is None:
        return None
    with_domes = statistics.median(r[name] for r in on)
    without = statistics.median(r[name] for r in off)
    return {
        "pass": name,
        "with_domes_ms": with_domes,
        "without_domes_ms": without,
        "dome_ms": with_domes - without,
        "dome_ratio": (with_domes - without) / with_domes if with_domes > 0 else None,
        "bake_ms": dome.stats.get("bake_ms"),
        "environment": dome.stats.get("environment"),
        "prefiltered": dome.stats.get("prefiltered"),
    }


def describe(cost: dict) -> str:
    return (f"domes: {cost['dome_ms']:.1f} ms of the {cost['pass']} pass's {cost['with_domes_ms']:.1f} "
            f"(without them {cost['without_domes_ms']:.1f}) = {cost['dome_ratio']:.2f} x; "
            f"prefilter once per render {cost['bake_ms']:.0f} ms "
            f"({cost['environment'][0]}x{cost['environment'][1]} environment)")
