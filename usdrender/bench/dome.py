"""`usdrender bench dome`: what the domes' occlusion costs, resolved per pixel in the lighting
pass (``resolution: full``, the first approach) and in the dome_occlusion pass at half and
quarter resolution, side by side in one session on one stage, each as a ratio to the G-buffer
pass of its own frames (docs/benchmarks.md: occlusion and indirect light together <= 1.0 x).
Every timed frame re-renders the maps (a moving camera or scene); ``still`` is the cost when
they are kept, and ``maps_kept`` checks that a frame of an unchanged scene does keep them."""

from __future__ import annotations

import json
from pathlib import Path

from rich.console import Console
from rich.table import Table

from usdrender.bench.dome_cost import describe_occlusion, occlusion_cost
from usdrender.bench.frame import DEFAULT_STAGE
from usdrender.resources import shader_dir

RESOLUTIONS = ("full", "half", "quarter")


def maps_kept(graph) -> bool:
    """Whether a frame after a frame, nothing changed between them, keeps the visibility maps."""
    node = next(n for n in graph.nodes if n.instance.type_name == "dome_visibility")
    maps = graph.resource(f"{node.name}.maps")
    graph.execute()
    before = maps.renders
    graph.execute()
    return maps.renders == before


def dome_benchmark(stage: str | None, pipeline: str | None, res: str, frames: int,
                   resolutions: str, json_path: str | None) -> dict:
    from usdrender import log
    from usdrender.errors import InputError
    from usdrender.pipeline import load_pipeline
    from usdrender.session import RenderSession
    from usdrender.timed_frames import TimedFrames

    asked = [r.strip() for r in resolutions.split(",") if r.strip()]
    unknown = [r for r in asked if r not in RESOLUTIONS]
    if unknown or not asked:
        raise InputError(f"--resolutions: {', '.join(unknown) or 'none'}: choose from "
                         f"{', '.join(RESOLUTIONS)}")
    stage = stage or str(shader_dir().parent / DEFAULT_STAGE)
    results = {}
    with RenderSession() as session:
        timing = TimedFrames(session)
        timing.load(stage)
        for resolution in asked:
            pl = load_pipeline(pipeline, ["lighting.dome_occlusion.enable=true",
                                          f"lighting.dome_occlusion.resolution={resolution}"], res)
            graph = timing.graph(pl)
            runs = timing.run(graph, frames, before=graph.host.persistent.invalidate)
            cost = occlusion_cost(graph, runs, frames)
            if cost is None:
                timing.release(graph)
                raise InputError(f"{stage}: no emitting DomeLight to occlude")
            cost["maps_kept"] = maps_kept(graph)
            results[resolution] = cost
            log.info(describe_occlusion(cost))  # as each finishes: a long run shows progress
            width, height = graph.size
            timing.release(graph)
        renderer = session.renderer
    log.take_warnings()
    result = {"benchmark": "dome", "stage": stage, "width": width, "height": height,
              "frames": frames, "resolutions": results, "gl_renderer": renderer}
    console = Console(width=140)
    console.print(f"bench dome: {Path(stage).name} at {width}x{height}, median of {frames} frames "
                  f"after a warm-up (maps re-rendered in each), {renderer}")
    table = Table()
    for column in ("resolved", "gbuffer ms", "maps ms", "resolve ms", "shading ms", "x gbuffer",
                   "x gbuffer, maps kept", "maps kept"):
        table.add_column(column, justify="left" if column == "resolved" else "right")
    for resolution, c in results.items():
        table.add_row(resolution, f"{c['gbuffer_ms']:.1f}", f"{c['maps_ms']:.1f}",
                      "-" if c["resolve_ms"] is None else f"{c['resolve_ms']:.1f}",
                      f"{c['shading_ms']:.1f}", f"{c['gbuffer_ratio']:.2f}", f"{c['still_ratio']:.2f}",
                      "yes" if c["maps_kept"] else "NO")
    console.print(table)
    if json_path:
        Path(json_path).write_text(json.dumps(result, indent=2))
    return result

