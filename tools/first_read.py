"""The first read of `bench scene`'s stages in fresh processes, two source trees alternated.

    python tools/first_read.py --a /tmp/main-tree --b . [--rounds 6] [--folder /tmp/first_read]

builds the three stages `bench scene` reads (1,000 meshes, a PointInstancer, one mesh) into
--folder once, then for each round and stage runs one fresh process per tree (PYTHONPATH set to
it, cwd the folder) that opens the stage and times its extraction as `bench scene` does
(TimedFrames.open: RenderSession.extract at the default time, keep_static False, after
usdrender.memory.tune_for_batch() as the CLI calls it). Prints each run and, per stage, the
medians of A and B and their ratio: wall, process CPU, main-thread CPU and page faults, with the
load average each run began at. A single run: `python tools/first_read.py --one STAGE`.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

STAGES = ("meshes.usdc", "instancer.usdc", "merged.usdc")


def one(stage: str) -> dict:
    """Time one first read of ``stage`` in this (fresh) process."""
    import resource
    import time

    from usdrender import memory

    memory.tune_for_batch()
    from usdrender.scene import resolve_time
    from usdrender.session import RenderSession

    def used() -> tuple[float, int]:
        r = resource.getrusage(resource.RUSAGE_SELF)
        return r.ru_utime + r.ru_stime, r.ru_minflt

    with RenderSession() as session:
        usd = session.open_stage(stage)
        timecode = resolve_time(usd, None)
        cpu, faults = used()
        main, start = time.thread_time(), time.perf_counter()
        scene = session.extract(timecode, keep_static=False)
        wall = time.perf_counter() - start
        main = time.thread_time() - main
        cpu2, faults2 = used()
    return {"extract_ms": wall * 1000, "cpu_ms": (cpu2 - cpu) * 1000, "main_cpu_ms": main * 1000,
            "faults": faults2 - faults, "Mtri_per_s": scene.triangle_count / wall / 1e6}


def _run(tree: str, stage: str, folder: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(Path(tree).resolve()))
    load = os.getloadavg()[0]
    out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--one", stage], cwd=folder,
                         env=env, capture_output=True, text=True, check=True)
    return dict(json.loads(out.stdout.strip().splitlines()[-1]), load=load)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--a", help="tree A (its root: usdrender/ inside)")
    parser.add_argument("--b", help="tree B")
    parser.add_argument("--rounds", type=int, default=6)
    parser.add_argument("--folder", default="/tmp/first_read", help="where the stages are built")
    parser.add_argument("--one", metavar="STAGE", help="time one first read here and print it")
    args = parser.parse_args()
    if args.one:
        print(json.dumps(one(args.one)))
        return
    if not (args.a and args.b):
        parser.error("--a and --b (or --one)")
    folder = Path(args.folder)
    if not all((folder / s).exists() for s in STAGES):
        folder.mkdir(parents=True, exist_ok=True)
        subprocess.run([sys.executable, "-c", "import sys; from pathlib import Path; from usdrender"
                        ".bench.scene import build_stages; build_stages(Path(sys.argv[1]))", str(folder)],
                       env=dict(os.environ, PYTHONPATH=str(Path(args.b).resolve())), check=True)
    runs: dict[tuple[str, str], list[dict]] = {}
    for _ in range(args.rounds):
        for stage in STAGES:
            for side, tree in (("A", args.a), ("B", args.b)):
                run = _run(tree, stage, folder)
                runs.setdefault((stage, side), []).append(run)
                print(side, stage, json.dumps({k: round(v, 2) for k, v in run.items()}), flush=True)
    for stage in STAGES:
        a, b = runs[stage, "A"], runs[stage, "B"]
        pairs = [y["extract_ms"] / x["extract_ms"] for x, y in zip(a, b, strict=True)]
        parts = []
        for key in ("extract_ms", "cpu_ms", "main_cpu_ms", "faults"):
            ma, mb = (statistics.median(r[key] for r in side) for side in (a, b))
            parts.append(f"{key} {ma:.0f} -> {mb:.0f} ({mb / ma:.2f})")
        loads = [r["load"] for r in a + b]
        print(f"{stage}: " + ", ".join(parts) + f"; B faster in {sum(p < 1 for p in pairs)} of "
              f"{len(pairs)} pairs; load {min(loads):.1f}-{max(loads):.1f}")


if __name__ == "__main__":
    main()
