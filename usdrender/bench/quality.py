"""`usdrender bench quality`: the default ``quality: fast`` against ``quality: reference`` (every
area light integrated over its shape, full PCSS) on the default scene and the shadowed bench
scene, side by side in one run: the lighting (with the shadow mask it reads) and G-buffer
passes' milliseconds of each (their frames alternate, so a loaded machine weighs on both alike)
and FLIP between their displayed images (mean and 99th percentile; docs/benchmarks.md bounds
them at 0.01 and 0.05)."""

from __future__ import annotations

import json
import statistics
import tempfile
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from usdrender.bench import shadowed_stage
from usdrender.bench.frame import DEFAULT_STAGE
from usdrender.resources import shader_dir

QUALITIES = ("fast", "reference")
FLIP_MEAN_BOUND, FLIP_P99_BOUND = 0.01, 0.05


def flip_stats(reference: np.ndarray, test: np.ndarray) -> dict[str, float]:
    """LDR FLIP between two displayed images (H x W x 3 in [0, 1]): its mean and 99th
    percentile over the pixels."""
    import flip_evaluator as flip

    ref, got = (np.ascontiguousarray(np.clip(np.nan_to_num(a[..., :3]), 0.0, 1.0), dtype=np.float32)
                for a in (reference, test))
    error, mean, _ = flip.evaluate(ref, got, "LDR", applyMagma=False)
    error = np.asarray(error, np.float32)
    return {"flip_mean": float(mean), "flip_p99": float(np.percentile(error, 99.0))}


def quality_overrides(pass_names: list[str], quality: str) -> list[str]:
    """``quality`` on every pass of the pipeline that shades lights."""
    return [f"{name}.quality={quality}" for name in pass_names if name in shadowed_stage.SHADING_PASSES]


def _compare(name: str, stage: str, pipeline: str | None, overrides: list[str], res: str,
             frames: int) -> dict:
    from usdrender.pipeline import load_pipeline
    from usdrender.session import RenderSession
    from usdrender.timed_frames import TimedFrames

    names = [p.name for p in load_pipeline(pipeline, [], res).passes]
    pipelines = {q: load_pipeline(pipeline, [*overrides, *quality_overrides(names, q)], res)
                 for q in QUALITIES}
    with RenderSession() as session:
        timing = TimedFrames(session)
        timing.load(stage)
        graphs = {q: timing.graph(p) for q, p in pipelines.items()}
        for graph in graphs.values():
            timing.warm(graph)
        runs: dict[str, list[dict[str, float]]] = {q: [] for q in QUALITIES}
        for _ in range(frames):  # A B A B: both see the same load
            for q, graph in graphs.items():
                runs[q] += timing.timed(graph, 1, before=graph.host.persistent.invalidate)
        images = {q: graph.read_aov("display").pixels for q, graph in graphs.items()}
        width, height = graphs["fast"].size
        for graph in graphs.values():
            timing.release(graph)
    result: dict = {"scene": name, "stage": stage, "width": width, "height": height, "frames": frames}
    for q in QUALITIES:
        # the shadow mask is the lighting's shadow filtering, moved out of its light loop
        lighting = statistics.median(r["lighting"] + r.get("shadow_mask", 0.0) for r in runs[q])
        gbuffer = statistics.median(r["gbuffer"] for r in runs[q])
        result[q] = {"lighting_ms": lighting, "gbuffer_ms": gbuffer,
                     "shadow_mask_ms": statistics.median(r.get("shadow_mask", 0.0) for r in runs[q]),
                     "lighting_over_gbuffer": lighting / gbuffer if gbuffer > 0 else None,
                     "total_ms": statistics.median(sum(r.values()) for r in runs[q])}
    result["fast_over_reference_lighting"] = (result["fast"]["lighting_ms"]
                                              / result["reference"]["lighting_ms"])
    result.update(flip_stats(images["reference"], images["fast"]))
    result["picture_holds"] = (result["flip_mean"] <= FLIP_MEAN_BOUND
                               and result["flip_p99"] <= FLIP_P99_BOUND)
    return result


def quality_benchmark(pipeline: str | None, res: str, frames: int, json_path: str | None) -> list[dict]:
    default = str(shader_dir().parent / DEFAULT_STAGE)
    results = [_compare("default", default, pipeline, [], res, frames)]
    from usdrender.pipeline import load_pipeline

    names = [p.name for p in load_pipeline(pipeline, [], res).passes]
    with tempfile.TemporaryDirectory() as folder:
        stage = shadowed_stage.write_stage(Path(folder))
        results.append(_compare("shadowed", str(stage), pipeline,
                                shadowed_stage.pipeline_overrides(names), res, frames))
    for r in results:
        r["benchmark"] = "quality"

    console = Console(width=140)
    table = Table(title=f"quality: fast against reference, median of {frames} alternating frames")
    for column in ("scene", "size", "fast lighting + mask ms", "fast gbuffer ms", "fast ratio",
                   "reference lighting ms", "reference gbuffer ms", "reference ratio",
                   "fast / reference", "FLIP mean", "FLIP p99"):
        table.add_column(column, justify="left" if column == "scene" else "right")
    for r in results:
        f, ref = r["fast"], r["reference"]
        table.add_row(r["scene"], f"{r['width']}x{r['height']}", f"{f['lighting_ms']:.0f}",
                      f"{f['gbuffer_ms']:.0f}", f"{f['lighting_over_gbuffer']:.2f}",
                      f"{ref['lighting_ms']:.0f}", f"{ref['gbuffer_ms']:.0f}",
                      f"{ref['lighting_over_gbuffer']:.2f}", f"{r['fast_over_reference_lighting']:.2f}",
                      f"{r['flip_mean']:.4f}", f"{r['flip_p99']:.4f}")
    console.print(table)
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(results, indent=2))
    return results
