"""`usdrender bench compare`: compare a sweep's variant with its baseline as CI does, the 11
files of the default pipeline (9 AOVs, beauty.exr, beauty.png) at 640x360, the variant the
bench sweep's `ssao.radius=1` against the default 0.5.

Before and after are measured side by side in one process, alternating (A B A B), so load on
the machine falls on both alike: "before" runs FLIP on every colour and display pair, as
compare did (``always_flip``); "after" is compare as it runs now, FLIP only where the pixel
metrics leave the verdict open. Verdicts must agree, and do: FLIP never turns a failing
image into a passing one."""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from usdrender.bench.results import write_json
from usdrender.resources import data_dir

VARIANT = "ssao.radius=1"
ROUNDS = 2


def _render(stage: str, res: str, out: Path, *extra: str) -> None:
    result = subprocess.run([sys.executable, "-m", "usdrender", "render", stage, "--res", res,
                             "-o", str(out), "-q", *extra], capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"usdrender render: {result.stderr.strip()[-400:]}")


def _timed(ref: Path, test: Path, always_flip: bool) -> tuple[float, dict]:
    from usdrender.compare import compare

    start = time.perf_counter()
    summary = compare(ref, test, always_flip=always_flip)
    seconds = time.perf_counter() - start
    flips = sum(1 for r in summary.results if r.metrics and r.metrics.flip_mean is not None
                and not (r.metrics.max_abs == 0 and r.metrics.flip_mean == 0.0))
    return seconds, {"verdicts": {r.name: r.status for r in summary.results}, "flip_runs": flips}


def compare_benchmark(res: str, json_path: str | None) -> dict:
    from rich.console import Console

    stage = str(data_dir("scenes") / "default.usda")
    with tempfile.TemporaryDirectory(prefix="usdrender-bench-compare-") as tmp:
        ref, test = Path(tmp) / "baseline", Path(tmp) / "variant"
        _render(stage, res, ref)
        _render(stage, res, test, "--set", VARIANT)
        _timed(ref, test, False)  # imports and first-use costs out of the figures
        runs: dict[str, list[float]] = {"before": [], "after": []}
        seen = {}
        for _ in range(ROUNDS):
            for name, always in (("before", True), ("after", False)):
                seconds, seen[name] = _timed(ref, test, always)
                runs[name].append(seconds)
        files = len(seen["after"]["verdicts"])
    before, after = statistics.median(runs["before"]), statistics.median(runs["after"])
    result = {"benchmark": "compare", "resolution": res, "variant": VARIANT, "files": files,
              "order": "A B A B", "runs_s": runs, "before_s": before, "after_s": after,
              "speedup": before / after, "flip_runs": {k: v["flip_runs"] for k, v in seen.items()},
              "verdicts_agree": seen["before"]["verdicts"] == seen["after"]["verdicts"],
              "verdicts": seen["after"]["verdicts"]}
    console = Console(width=140)
    console.print(f"bench compare: {files} files at {res}, {VARIANT} against the default; A B A B")
    times = {k: ", ".join(f"{s:.2f}" for s in v) for k, v in runs.items()}
    console.print(f"  before (FLIP on every colour pair, {seen['before']['flip_runs']} runs): "
                  f"{times['before']} s; after ({seen['after']['flip_runs']} FLIP runs): {times['after']} s; "
                  f"{result['speedup']:.1f} x; verdicts agree: {result['verdicts_agree']}", soft_wrap=True)
    write_json(json_path, result)
    return result
