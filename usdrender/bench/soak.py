"""`usdrender bench soak`: a long frame range through `usdrender render`'s own code, with the
process's resident memory sampled before every frame, so growth per frame shows (target: under
2 % over 500 frames at 320 x 180 after the warm-up, by the least-squares trend)."""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np
from rich.console import Console

TARGET_PERCENT = 2.0


def resident_kib() -> int:
    """The resident set now (not the peak): /proc/self/statm's second field."""
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") // 1024


def soak_benchmark(stage: str | None, pipeline: str | None, res: str, frames: int, warmup: int,
                   json_path: str | None) -> dict:
    from usdrender import signals
    from usdrender.errors import InputError
    from usdrender.render import RenderRequest, render
    from usdrender.resources import data_dir

    if not 0 <= warmup < frames:
        raise InputError(f"--warmup {warmup}: must be at least 0 and below --frames {frames}")
    stage = stage or str(data_dir("scenes") / "default.usda")
    samples: list[int] = []
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="usdrender-soak-") as out, \
            signals.observe_frames(lambda done, total: samples.append(resident_kib())):
        manifest = render(RenderRequest(stage=stage, pipeline=pipeline, outdir=out, resolution=res,
                                        frames=f"1:{frames}"))
    seconds = time.perf_counter() - start
    rss = np.array(samples, dtype=np.float64)  # before each frame, and after the last
    after = rss[warmup:]
    slope = float(np.polyfit(np.arange(after.size), after, 1)[0]) if after.size > 1 else 0.0
    result = {
        "stage": stage, "pipeline": manifest["pipeline"]["source"],
        "width": manifest["resolution"][0], "height": manifest["resolution"][1],
        "frames": frames, "warmup_frames": warmup, "seconds": seconds,
        "gl_renderer": manifest["gl_renderer"],
        "rss_first_frame_kib": int(rss[0]), "rss_after_warmup_kib": int(after[0]),
        "rss_end_kib": int(rss[-1]),
        "growth_kib": int(after[-1] - after[0]),
        "growth_percent": float(100.0 * (after[-1] - after[0]) / after[0]),
        "growth_kib_per_frame": slope,
        # the trend over the range: one sample's own noise (buffers the allocator keeps, a
        # frame's read-backs) is several % of the RSS
        "fitted_growth_percent": float(100.0 * slope * (frames - warmup) / after[0])
        if after.size > 1 else 0.0,
        "target_percent": TARGET_PERCENT,
    }
    result["met"] = result["fitted_growth_percent"] < TARGET_PERCENT
    Console(highlight=False, soft_wrap=True).print(
        f"bench soak: {frames} frames at {result['width']}x{result['height']} in {seconds:.0f} s; RSS "
        f"{after[0] / 1024:.1f} MiB after {warmup} warm-up frame(s), {rss[-1] / 1024:.1f} MiB at the "
        f"end (+{result['growth_percent']:.2f} %); trend {slope:.1f} KiB/frame = "
        f"+{result['fitted_growth_percent']:.2f} % over the range, target < {TARGET_PERCENT} % "
        f"({'met' if result['met'] else 'NOT met'})")
    if json_path:
        Path(json_path).write_text(json.dumps(result, indent=2))
    return result
