"""`usdrender bench storm`: whole processes against Hydra Storm on one stage and camera, as a
user runs them: `usdrender render` and `storm_ref.py` (Storm inside Blender's `bpy` wheel, in a
venv of its own), each with a shader cache of its own, A B A B per resolution. The first pair
starts from empty caches (the first picture a fresh farm node pays for), the later pairs reuse
what the first filled. Wall seconds, and CPU seconds (user + system of the child and its
threads), which a loaded machine disturbs less."""

from __future__ import annotations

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

from usdrender.bench.results import write_json
from usdrender.errors import InputError
from usdrender.gpu.shader_cache import driver_variables
from usdrender.resources import shader_dir

DEFAULT_STAGE = "scenes/default.usda"
STORM_PYTHON_ENV = "USDRENDER_STORM_PYTHON"  # the bpy venv's python
STORM_REF_ENV = "USDRENDER_STORM_REF"  # storm_ref.py
DEFAULT_STORM_REF = "../shared/tools/storm_ref.py"


def _timed(args: list[str], env: dict[str, str]) -> dict:
    """One child process: wall and CPU seconds, or what made it fail."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(args, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if done.returncode != 0:
        raise RuntimeError(f"bench storm: {Path(args[1]).name if len(args) > 1 else args[0]} exited "
                           f"{done.returncode}: {(done.stderr or done.stdout).strip()[-400:]}")
    return {"wall_s": wall, "cpu_s": cpu}


def _locate(storm_python: str | None, storm_ref: str | None) -> tuple[str, str]:
    python = storm_python or os.environ.get(STORM_PYTHON_ENV)
    script = storm_ref or os.environ.get(STORM_REF_ENV) or str(shader_dir().parent / DEFAULT_STORM_REF)
    if not python:
        raise InputError(f"bench storm: give --storm-python (or ${STORM_PYTHON_ENV}): the python of a "
                         "venv with bpy, e.g. python3 -m venv .storm && .storm/bin/pip install bpy "
                         "'numpy<2' moderngl")
    if not Path(python).is_file():
        raise InputError(f"bench storm: --storm-python {python}: no such file")
    if not Path(script).is_file():
        raise InputError(f"bench storm: --storm-ref {script}: no such file")
    return python, script


def storm_benchmark(stage: str | None, resolutions: str, repeats: int, storm_python: str | None,
                    storm_ref: str | None, camera: str | None, json_path: str | None) -> dict:
    python, script = _locate(storm_python, storm_ref)
    stage = str(Path(stage or shader_dir().parent / DEFAULT_STAGE).resolve())
    sizes = [tuple(int(v) for v in r.lower().split("x")) for r in resolutions.split(",")]
    rows = []
    for width, height in sizes:
        runs: dict[str, list[dict]] = {"usdrender": [], "storm": []}
        with tempfile.TemporaryDirectory(prefix="usdrender-bench-storm-") as tmp:
            root = Path(tmp)
            ours_env = {**os.environ, **driver_variables(root / "cache-usdrender")}
            storm_env = {**os.environ, **driver_variables(root / "cache-storm")}
            ours = [sys.executable, "-m", "usdrender", "render", stage, "-o", str(root / "out"),
                    "--res", f"{width}x{height}", "--shader-cache", str(root / "cache-usdrender")]
            storm = [python, script, stage, str(root / "storm.png"), "--width", str(width)]
            if camera:
                ours += ["--camera", camera]
                storm += ["--camera", camera]
            for _ in range(repeats):  # A B A B: both see the same load
                runs["usdrender"].append(_timed(ours, ours_env))
                runs["storm"].append(_timed(storm, storm_env))
        rows.append(_row(width, height, runs))
    result = {"benchmark": "storm", "stage": stage, "repeats": repeats, "storm_ref": script,
              "resolutions": rows}
    _print(result)
    write_json(json_path, [result])
    return result


def _row(width: int, height: int, runs: dict[str, list[dict]]) -> dict:
    def ratio(key: str, pick) -> float:
        return pick([r[key] for r in runs["usdrender"]]) / pick([r[key] for r in runs["storm"]])

    def later(values):  # the runs with the caches the first pair filled
        return statistics.median(values[1:] or values)

    return {
        "res": f"{width}x{height}", "runs": runs,
        "first_wall_ratio": ratio("wall_s", lambda v: v[0]),
        "first_cpu_ratio": ratio("cpu_s", lambda v: v[0]),
        "filled_wall_ratio": ratio("wall_s", later),
        "filled_cpu_ratio": ratio("cpu_s", later),
    }


def _print(result: dict) -> None:
    console = Console(width=140)
    console.print(f"bench storm: {Path(result['stage']).name}, whole processes A B A B "
                  f"({result['repeats']} each); usdrender ÷ Storm")
    table = Table()
    for column in ("res", "first: wall / CPU s (ours | Storm)", "first ratio wall / CPU",
                   "filled caches ratio wall / CPU"):
        table.add_column(column, justify="right")
    for row in result["resolutions"]:
        ours, storm = row["runs"]["usdrender"][0], row["runs"]["storm"][0]
        first = f"{ours['wall_s']:.1f} / {ours['cpu_s']:.1f} | {storm['wall_s']:.1f} / {storm['cpu_s']:.1f}"
        table.add_row(row["res"], first,
                      f"{row['first_wall_ratio']:.2f} / {row['first_cpu_ratio']:.2f}",
                      f"{row['filled_wall_ratio']:.2f} / {row['filled_cpu_ratio']:.2f}")
    console.print(table)
