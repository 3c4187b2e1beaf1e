"""`usdrender bench batch`: frame ranges as a farm runs them. A generated animated stage (a
static set of about 100,000 triangles, moving objects and a moving camera) rendered at 960x540
through the default pipeline, serially, with --workers 2 and through a Dask LocalCluster, each
a fresh `usdrender render` process as a farm would start it. It records frames per second, the
steady frame period over the sum of the pass times (with only beauty.exr and beauty.png, and
with every AOV), start-up (process start to the first pass: cold, with a primed shader cache,
and warm, against the bare import time of the libraries), and RSS at frames 10, 50 and 100."""

from __future__ import annotations

import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from usdrender.bench.results import write_json

FRAMES = 100
IMPORTS = "import pxr.Usd, pxr.UsdGeom, OpenImageIO, PyOpenColorIO, moderngl"


def build_stage(path: Path, frames: int = FRAMES) -> Path:
    """A ground, a field of boxes and spheres that do not move (the set: ~100k triangles),
    five spheres flying through it, a camera dollying and turning, a sun and four lights."""
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, Vt

    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(frames)
    rng = np.random.default_rng(3)
    n = 160  # ground: 160 x 160 quads = 51,200 triangles
    xs, zs = np.meshgrid(np.linspace(-20, 20, n + 1), np.linspace(-20, 20, n + 1))
    ys = 0.15 * np.sin(xs * 0.7) * np.cos(zs * 0.5)
    points = np.stack([xs.ravel(), ys.ravel(), zs.ravel()], -1).astype(np.float32)
    i, j = np.meshgrid(np.arange(n), np.arange(n))
    a = (j * (n + 1) + i).ravel()
    quads = np.stack([a, a + n + 1, a + n + 2, a + 1], -1).astype(np.int32)
    ground = UsdGeom.Mesh.Define(stage, "/World/Set/Ground")
    ground.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))
    ground.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(quads), 4, np.int32)))
    ground.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(quads.ravel()))
    ground.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    for k in range(60):  # 60 spheres of 96 x 48 segments, tessellated: ~ 50k triangles
        x, z = rng.uniform(-16, 16, 2)
        prim = UsdGeom.Sphere.Define(stage, f"/World/Set/Ball{k:02d}")
        prim.CreateRadiusAttr(float(rng.uniform(0.3, 0.8)))
        prim.AddTranslateOp().Set(Gf.Vec3d(float(x), 0.8, float(z)))
        prim.CreateDisplayColorAttr([Gf.Vec3f(*map(float, rng.uniform(0.2, 0.9, 3)))])
    for k in range(5):
        mover = UsdGeom.Sphere.Define(stage, f"/World/Movers/Ball{k}")
        mover.CreateRadiusAttr(0.5)
        op = mover.AddTranslateOp()
        for f in range(1, frames + 1):
            angle = 2 * math.pi * (f / frames + k / 5)
            op.Set(Gf.Vec3d(8 * math.cos(angle), 1.5 + 0.5 * math.sin(3 * angle), 8 * math.sin(angle)), f)
    cam = UsdGeom.Camera.Define(stage, "/World/Camera")
    cam.CreateFocalLengthAttr(30.0)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.1, 200))
    translate, rotate = cam.AddTranslateOp(), cam.AddRotateYOp()
    for f in range(1, frames + 1):
        t = f / frames
        translate.Set(Gf.Vec3d(0, 3.0, 22 - 8 * t), f)
        rotate.Set(-20 + 40 * t, f)
    sun = UsdLux.DistantLight.Define(stage, "/World/Lights/Sun")
    sun.CreateIntensityAttr(2.0)
    UsdGeom.Xformable(sun).AddRotateXYZOp().Set(Gf.Vec3f(-50, 30, 0))
    for k in range(4):
        bulb = UsdLux.SphereLight.Define(stage, f"/World/Lights/Bulb{k}")
        bulb.CreateIntensityAttr(30.0)
        bulb.CreateRadiusAttr(0.2)
        UsdGeom.Xformable(bulb).AddTranslateOp().Set(Gf.Vec3d(-12 + 8 * k, 2.5, 0))
    stage.GetRootLayer().Save()
    del Sdf
    return path


def _run(args: list[str], env=None) -> tuple[float, subprocess.CompletedProcess]:
    start = time.time()
    result = subprocess.run([sys.executable, "-m", "usdrender", *args], capture_output=True,
                            text=True, env={**os.environ, **(env or {})})
    if result.returncode != 0:
        raise RuntimeError(f"usdrender {' '.join(args)} failed: {result.stderr.strip()[-500:]}")
    return start, result


def _summary(folder: Path) -> dict:
    return json.loads((folder / "render.json").read_text())


def steady(summary: dict) -> dict:
    """Frame period (median interval between commits after frame 10), the median sum of the
    pass times, their ratio, frames per second and RSS at frames 10, 50 and 100."""
    frames = [f for f in summary["frames"] if f["status"] == "done"]
    committed = np.array([f["committed_at"] for f in frames])
    periods = np.diff(committed)[10:]
    passes = [sum(f["timings_ms"]["passes"].values()) / 1000 for f in frames[10:]]
    period = float(np.median(periods)) if len(periods) else math.nan
    rss = {str(n): frames[n - 1]["rss_mib"] for n in (10, 50, 100)
           if n <= len(frames) and "rss_mib" in frames[n - 1]}
    return {"frames": len(frames), "fps": 1.0 / period if period > 0 else math.nan,
            "frame_period_s": period, "pass_sum_s": statistics.median(passes) if passes else math.nan,
            "period_over_passes": period / statistics.median(passes) if passes else math.nan,
            "rss_mib": rss,
            "rss_growth_10_100": (rss["100"] / rss["10"] - 1.0) if {"10", "100"} <= set(rss) else None}


def startup(summary: dict, started: float) -> float:
    """Seconds from the process's start to its first pass."""
    return summary["started_first_pass_at"] - started


def import_time(repeats: int = 3) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", IMPORTS], check=True, capture_output=True)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def batch_benchmark(res: str, frames: int, json_path: str | None) -> dict:
    from rich.console import Console
    from rich.table import Table

    with tempfile.TemporaryDirectory(prefix="usdrender-bench-batch-") as tmp:
        tmp = Path(tmp)
        stage = str(build_stage(tmp / "anim.usdc", frames))
        common = [stage, "--res", res, "--frames", f"1:{frames}", "--progress", "none"]
        runs = {}
        # start-up: cold (an empty shader cache), primed (a cache `warmup` filled), warm
        cache = tmp / "cache"
        started, _ = _run(["render", stage, "--res", res, "-o", str(tmp / "cold"),
                           "--shader-cache", str(tmp / "empty")])
        cold = startup(_summary(tmp / "cold"), started)
        _run(["warmup", stage, "--res", res, "--shader-cache", str(cache)])
        started, _ = _run(["render", stage, "--res", res, "-o", str(tmp / "primed"),
                           "--shader-cache", str(cache)])
        primed = startup(_summary(tmp / "primed"), started)
        started, _ = _run(["render", stage, "--res", res, "-o", str(tmp / "warm"),
                           "--shader-cache", str(cache)])
        warm = startup(_summary(tmp / "warm"), started)
        bare = import_time()
        for name, extra in (("serial, beauty only", ["--set", "aovs=[]"]),
                            ("serial, every AOV", []),
                            ("--workers 2, every AOV", ["--workers", "2"])):
            out = tmp / name.replace(" ", "_").replace(",", "")
            start = time.perf_counter()
            _run(["render", *common, "-o", str(out), "--shader-cache", str(cache), *extra])
            wall = time.perf_counter() - start
            runs[name] = {**steady(_summary(out)), "wall_s": wall, "fps_overall": frames / wall}
        try:
            from distributed import LocalCluster

            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                              dashboard_address=None) as cluster:
                out = tmp / "dask"
                start = time.perf_counter()
                _run(["render", *common, "-o", str(out), "--scheduler", cluster.scheduler_address],
                     {"USDRENDER_SHADER_CACHE": str(cache)})
                wall = time.perf_counter() - start
                runs["Dask LocalCluster, 2 workers"] = {**steady(_summary(out)), "wall_s": wall,
                                                        "fps_overall": frames / wall}
        except ImportError:
            pass
        renderer = _summary(tmp / "warm").get("gl_renderer")
    result = {"benchmark": "batch", "resolution": res, "frames": frames, "runs": runs,
              "startup_s": {"cold": cold, "primed_cache": primed, "warm": warm, "bare_imports": bare},
              "ratios": {"primed_over_warm": primed / warm, "warm_over_imports": warm / bare},
              "gl_renderer": renderer}
    console = Console(width=140)
    console.print(f"bench batch: {frames} frames at {res}; {renderer}", soft_wrap=True)
    table = Table()
    for col in ("run", "fps (steady)", "fps (wall)", "period s", "passes s", "period ÷ passes",
                "RSS 10/50/100 MiB"):
        table.add_column(col, justify="left" if col == "run" else "right")
    for name, r in runs.items():
        rss = "/".join(f"{r['rss_mib'].get(k, math.nan):.0f}" for k in ("10", "50", "100"))
        table.add_row(name, f"{r['fps']:.2f}", f"{r['fps_overall']:.2f}", f"{r['frame_period_s']:.3f}",
                      f"{r['pass_sum_s']:.3f}", f"{r['period_over_passes']:.2f}", rss)
    console.print(table)
    s = result["startup_s"]
    console.print(f"start-up to the first pass: cold {s['cold']:.2f} s, primed cache "
                  f"{s['primed_cache']:.2f} s, "
                  f"warm {s['warm']:.2f} s; bare imports {s['bare_imports']:.2f} s "
                  f"(warm ÷ imports {result['ratios']['warm_over_imports']:.2f}, primed ÷ warm "
                  f"{result['ratios']['primed_over_warm']:.2f})", soft_wrap=True)
    write_json(json_path, result)
    return result
