"""`usdrender bench programs`: what llvmpipe spends on each program a render of a stage uses,
and how long the first picture takes with an empty shader cache and with the one that run
filled. Each run is a fresh process (the driver reads its cache's location when it loads):
it renders one frame, then a second, and reports per program its compile and link time, per
pass its first frame's time less its second's (llvmpipe compiles a program's fragment code
again at its first draws, per texture and target state), and per material program variant
both. The parent times each process whole, A B A B: empty, filled, empty, filled. Then, as
whole `usdrender` processes in turn, each with a cache of its own: a render from an empty
cache, `usdrender warmup` into an empty cache, and a render from the cache the warm-up
filled (issue 21: the warm-up no slower than the render, and the render after it adding no
file), in wall and CPU seconds (user + system, llvmpipe's threads included: steadier than
wall time on a shared machine)."""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

from usdrender.resources import shader_dir

DEFAULT_STAGE = "scenes/default.usda"
MATERIAL_PASSES = ("gbuffer", "forward", "transparent")


def measure(stage: str, pipeline: str | None, res: str, cache: str) -> dict:
    """In this process (whose GL driver has not loaded yet): one frame of ``stage`` through
    ``pipeline`` with the shader cache at ``cache``, then a second."""
    from usdrender.gpu.shader_cache import cache_files, use_shader_cache
    from usdrender.pipeline import load_pipeline
    from usdrender.session import RenderSession
    from usdrender.timed_frames import TimedFrames

    folder = use_shader_cache(cache)
    before = cache_files(folder)
    pl = load_pipeline(pipeline, [], res)
    start = time.perf_counter()
    with RenderSession() as session:
        timing = TimedFrames(session)
        timing.load(stage)
        graph = timing.graph(pl)
        first = graph.execute()
        first_s = time.perf_counter() - start
        second = graph.execute()
        variants = []
        for node in graph.nodes:
            programs = getattr(node.instance, "programs", None)
            if node.instance.type_name not in MATERIAL_PASSES or programs is None:
                continue
            for variant in programs.variants:
                program, _ = programs.get(graph.contexts[node.name], variant)
                variants.append({"pass": node.name, "variant": variant.label,
                                 "link_ms": program.link_ms})
        result = {
            "first_frame_s": first_s,
            "link_ms": [[label, ms] for label, ms in session.programs.link_ms],
            "programs": session.programs.compiled,
            "first_pass_ms": first, "second_pass_ms": second,
            "first_draw_ms": {name: first[name] - second.get(name, 0.0) for name in first},
            "material_variants": variants,
            "materials": len(timing.scene.materials),
        }
        timing.release(graph)
    result["cache_files_added"] = cache_files(folder) - before
    return result


def _child(stage: str, pipeline: str | None, res: str, cache: str) -> tuple[dict, float]:
    code = ("import json, sys; from usdrender.bench.programs import measure; "
            "print(json.dumps(measure(*json.loads(sys.argv[1]))))")
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", code, json.dumps([stage, pipeline, res, cache])],
                          capture_output=True, text=True, check=False)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"bench programs: the measuring process failed: {done.stderr.strip()[-400:]}")
    return json.loads(done.stdout.strip().splitlines()[-1]), seconds


def _process(args: list[str]) -> dict:
    """One whole `usdrender` process: wall and CPU seconds."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "usdrender", *args], capture_output=True,
                          text=True, check=False)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise RuntimeError(f"bench programs: usdrender {args[0]} failed: {done.stderr.strip()[-400:]}")
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    return {"wall_s": wall, "cpu_s": cpu}


def warmup_runs(stage: str, pipeline: str | None, res: str, repeats: int) -> dict:
    """A cold render, a warm-up and the render after it, ``repeats`` times in turn."""
    from usdrender.gpu.shader_cache import cache_files

    runs = []
    common = ["-p", pipeline or "default", "--res", res]
    for _ in range(repeats):
        with tempfile.TemporaryDirectory(prefix="usdrender-bench-warmup-") as tmp:
            caches = {kind: os.path.join(tmp, kind) for kind in ("cold", "warmed")}
            run = {"render_cold": _process(["render", stage, *common, "-o", os.path.join(tmp, "a"),
                                            "--shader-cache", caches["cold"]]),
                   "warmup": _process(["warmup", stage, *common, "--shader-cache", caches["warmed"]])}
            primed = cache_files(Path(caches["warmed"]))
            run["render_after_warmup"] = _process(["render", stage, *common, "-o", os.path.join(tmp, "b"),
                                                   "--shader-cache", caches["warmed"]])
            run["files_added_after_warmup"] = cache_files(Path(caches["warmed"])) - primed
            runs.append(run)
    median = {kind: {unit: statistics.median(r[kind][unit] for r in runs) for unit in ("wall_s", "cpu_s")}
              for kind in ("render_cold", "warmup", "render_after_warmup")}
    return {"runs": runs, "median": median,
            "warmup_over_render": {unit: median["warmup"][unit] / median["render_cold"][unit]
                                   for unit in ("wall_s", "cpu_s")},
            "files_added_after_warmup": max(r["files_added_after_warmup"] for r in runs)}


def programs_benchmark(stage: str | None, pipeline: str | None, res: str, repeats: int,
                       json_path: str | None) -> dict:
    stage = stage or str(shader_dir().parent / DEFAULT_STAGE)
    runs = {"empty": [], "filled": []}
    for _ in range(repeats):
        with tempfile.TemporaryDirectory(prefix="usdrender-bench-cache-") as cache:
            for kind in ("empty", "filled"):
                measured, seconds = _child(stage, pipeline, res, cache)
                runs[kind].append({"process_s": seconds, **measured})
    empty = runs["empty"]
    median = {kind: statistics.median(r["process_s"] for r in rs) for kind, rs in runs.items()}
    result = {
        "benchmark": "programs", "stage": stage, "pipeline": pipeline or "default", "res": res,
        "repeats": repeats, "process_s": median,
        "filled_ratio": median["filled"] / median["empty"] if median["empty"] > 0 else None,
        "link_ms_total": {k: statistics.median(sum(ms for _, ms in r["link_ms"]) for r in rs)
                          for k, rs in runs.items()},
        "first_draw_ms_total": {k: statistics.median(sum(r["first_draw_ms"].values()) for r in rs)
                                for k, rs in runs.items()},
        "programs": empty[0]["programs"], "materials": empty[0]["materials"],
        "material_variants": empty[0]["material_variants"],
        "runs": runs,
        "warmup": warmup_runs(stage, pipeline, res, repeats),
    }
    console = Console(width=140)
    console.print(f"bench programs: {Path(stage).name} at {res}, {result['materials']} materials, "
                  f"{result['programs']} programs; whole process, median of {repeats} (A B A B)")
    table = Table()
    for column in ("shader cache", "process s", "compile+link ms", "first draws ms",
                   "cache files added"):
        table.add_column(column, justify="right")
    for kind, rs in runs.items():
        table.add_row(kind, f"{median[kind]:.2f}", f"{result['link_ms_total'][kind]:.0f}",
                      f"{result['first_draw_ms_total'][kind]:.0f}",
                      str(max(r["cache_files_added"] for r in rs)))
    console.print(table)
    variants = Table(title="material program variants (empty cache)")
    for column in ("pass", "variant", "compile+link ms"):
        variants.add_column(column)
    for row in result["material_variants"]:
        variants.add_row(row["pass"], row["variant"], f"{row['link_ms']:.0f}")
    console.print(variants)
    warm = result["warmup"]
    ratio = warm["warmup_over_render"]
    cold, warmed = warm["median"]["render_cold"], warm["median"]["warmup"]
    console.print(
        f"whole processes, medians: render from an empty cache {cold['wall_s']:.2f} s "
        f"({cold['cpu_s']:.2f} s CPU), warmup {warmed['wall_s']:.2f} s ({warmed['cpu_s']:.2f} s CPU): "
        f"{ratio['wall_s']:.2f} x the render ({ratio['cpu_s']:.2f} x in CPU); the render after it "
        f"{warm['median']['render_after_warmup']['wall_s']:.2f} s, adding "
        f"{warm['files_added_after_warmup']} cache files", soft_wrap=True)
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps([result], indent=2))
    return result
