"""`usdrender bench sweep`: a 3 x 3 sweep of SSAO and SSR parameters over the default scene at
960x540, against what its frames cost: the pass time of one variant rendered alone (median of
three warm runs) times nine, plus one start-up (process start to first pass). Each run is a
fresh process, as a user starts it; all share one primed shader cache.

The sweep runs four times: scored with FLIP and with `--score none`, each as it runs by default
(the graph kept from variant to variant, only the passes a change reaches run again) and with
`--no-reuse` (every pass of every variant). Besides the total against the budget, each run
reports its overhead: the total less the passes that actually ran and one start-up, per
variant, which reuse cannot hide."""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from usdrender.resources import data_dir

VARY = ("ssao.radius=0.25,0.5,1", "ssr.max_steps=32,64,128")
RUNS = (("flip", True), ("none", True), ("flip", False), ("none", False))


def _run(args: list[str]) -> float:
    start = time.time()
    result = subprocess.run([sys.executable, "-m", "usdrender", *args], capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"usdrender {' '.join(args)}: {result.stderr.strip()[-400:]}")
    return start


def run_name(score: str, reuse: bool) -> str:
    return f"{score}{'' if reuse else ' --no-reuse'}"


def sweep_run(stage: str, res: str, out: Path, score: str, reuse: bool, cache: list[str],
              startup_s: float) -> dict:
    """One sweep process and what its sweep.json says of it."""
    start = time.perf_counter()
    _run(["sweep", stage, "--res", res, "-o", str(out), "--vary", VARY[0], "--vary", VARY[1],
          "--score", score, *([] if reuse else ["--no-reuse"]), *cache])
    total = time.perf_counter() - start
    sweep = json.loads((out / "sweep.json").read_text())
    passes = [r["total_ms"] / 1000 for r in sweep["variants"]]
    overhead = total - sum(passes) - startup_s
    return {"total_s": total, "phases_s": sweep["phases_s"], "variant_pass_s": passes,
            "passes_run_s": sum(passes), "overhead_s": overhead,
            "overhead_per_variant_s": overhead / len(passes),
            "reused_passes": sum(len(r["reused"]) for r in sweep["variants"]),
            "files_copied": sweep["session"].get("files_copied", 0),
            "scored_in_worker": sweep["session"].get("scored_in_worker", 0)}


def sweep_benchmark(res: str, json_path: str | None) -> dict:
    from rich.console import Console

    stage = str(data_dir("scenes") / "default.usda")
    with tempfile.TemporaryDirectory(prefix="usdrender-bench-sweep-") as tmp:
        tmp = Path(tmp)
        cache = ["--shader-cache", str(tmp / "cache")]
        _run(["warmup", stage, "--res", res, *cache])
        singles = []
        for i in range(3):
            started = _run(["render", stage, "--res", res, "-o", str(tmp / f"one{i}"), *cache])
            summary = json.loads((tmp / f"one{i}" / "render.json").read_text())
            singles.append({"pass_s": sum(summary["timings_ms"]["passes"].values()) / 1000,
                            "startup_s": summary["started_first_pass_at"] - started})
        pass_s = statistics.median(s["pass_s"] for s in singles)
        startup_s = statistics.median(s["startup_s"] for s in singles)
        results = {}
        for score, reuse in RUNS:
            out = tmp / f"sweep_{score}_{int(reuse)}"
            results[run_name(score, reuse)] = sweep_run(stage, res, out, score, reuse, cache, startup_s)
        renderer = json.loads((tmp / "one0" / "render.json").read_text())["gl_renderer"]
    budget = 9 * pass_s + startup_s
    result = {"benchmark": "sweep", "resolution": res, "vary": list(VARY), "one_variant_pass_s": pass_s,
              "startup_s": startup_s, "budget_s": budget,
              "runs": {k: {**v, "ratio_to_budget": v["total_s"] / budget} for k, v in results.items()},
              "gl_renderer": renderer}
    console = Console(width=140)
    console.print(f"bench sweep: 3 x 3 ({', '.join(VARY)}) at {res}; {renderer}", soft_wrap=True)
    console.print(f"one variant: passes {pass_s:.2f} s, start-up {startup_s:.2f} s; budget 9 x passes + "
                  f"start-up = {budget:.2f} s")
    for name, r in result["runs"].items():
        phases = ", ".join(f"{k} {v:.1f} s" for k, v in r["phases_s"].items())
        console.print(f"  --score {name}: {r['total_s']:.2f} s = {r['ratio_to_budget']:.2f} x the budget; "
                      f"passes run {r['passes_run_s']:.2f} s, overhead {r['overhead_per_variant_s']:.2f} s "
                      f"a variant ({phases})", soft_wrap=True)
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(result, indent=2))
    return result
