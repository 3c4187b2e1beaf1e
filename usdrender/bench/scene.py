"""`usdrender bench scene`: a generated stage with 1,000,000 triangles in 1,000 meshes and a
PointInstancer of 100,000 instances; stage open, extraction, upload and frame times, and
instanced drawing against the same triangles drawn as one mesh."""

from __future__ import annotations

import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, Vt
from rich.console import Console
from rich.table import Table


def _grid(nx: int, ny: int, size: float = 1.0):
    """A grid of nx x ny quads: points, counts, indices (2 nx ny triangles)."""
    xs, ys = np.meshgrid(np.linspace(0, size, nx + 1), np.linspace(0, size, ny + 1))
    points = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], -1)
    i, j = np.meshgrid(np.arange(nx), np.arange(ny))
    a = (j * (nx + 1) + i).ravel()
    quads = np.stack([a, a + 1, a + nx + 2, a + nx + 1], -1)
    return points, np.full(len(quads), 4, np.int32), quads.ravel().astype(np.int32)


def _mesh(stage, path, points, counts, indices, translate=None):
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(counts))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(indices))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    if translate is not None:
        mesh.AddTranslateOp().Set(Gf.Vec3d(*translate))
    return mesh


def build_stages(folder: Path, meshes: int = 1000, instances: int = 100_000):
    """Three stages: many meshes, one instancer, and the instancer's triangles as one mesh."""
    rng = np.random.default_rng(7)
    many = Usd.Stage.CreateNew(str(folder / "meshes.usdc"))
    points, counts, indices = _grid(25, 20)  # 1,000 triangles
    for k in range(meshes):
        _mesh(many, f"/World/M{k:04d}", points, counts, indices,
              (k % 40 * 1.2 - 24, k // 40 * 1.2 - 15, 0))
    UsdLux.DistantLight.Define(many, "/World/Sun")
    many.Save()

    proto_points, proto_counts, proto_indices = _grid(5, 1, 0.1)  # 10 triangles
    positions = rng.uniform([-20, -12, -5], [20, 12, 5], (instances, 3)).astype(np.float32)
    inst = Usd.Stage.CreateNew(str(folder / "instancer.usdc"))
    pi = UsdGeom.PointInstancer.Define(inst, "/World/Field")
    _mesh(inst, "/World/Field/Proto", proto_points, proto_counts, proto_indices)
    pi.CreatePrototypesRel().SetTargets([Sdf.Path("/World/Field/Proto")])
    pi.CreateProtoIndicesAttr(Vt.IntArray.FromNumpy(np.zeros(instances, np.int32)))
    pi.CreatePositionsAttr(Vt.Vec3fArray.FromNumpy(positions))
    UsdLux.DistantLight.Define(inst, "/World/Sun")
    inst.Save()

    merged = Usd.Stage.CreateNew(str(folder / "merged.usdc"))
    n = len(proto_points)
    all_points = (proto_points[None] + positions[:, None]).reshape(-1, 3)
    all_indices = (proto_indices.reshape(1, -1) + (np.arange(instances) * n)[:, None]).ravel()
    _mesh(merged, "/World/One", all_points, np.tile(proto_counts, instances), all_indices.astype(np.int32))
    UsdLux.DistantLight.Define(merged, "/World/Sun")
    merged.Save()
    return folder / "meshes.usdc", folder / "instancer.usdc", folder / "merged.usdc"


EXTRACT_TARGET = 6.0  # M triangles/s on the first read, every stage (issue 21)


def time_s(call) -> float:
    """Seconds ``call()`` takes."""
    start = time.perf_counter()
    call()
    return time.perf_counter() - start


def _measure(path: Path, res: str, frames: int) -> dict:
    from usdrender import log
    from usdrender.pipeline import load_pipeline
    from usdrender.scene import resolve_time
    from usdrender.session import RenderSession
    from usdrender.timed_frames import TimedFrames

    pl = load_pipeline(None, [], res)
    with RenderSession() as session:
        timing = TimedFrames(session)
        scene = timing.open(str(path), keep_static=False)  # as one frame
        timecode = resolve_time(session.stage, None)
        warm = time_s(lambda: session.extract(timecode, keep_static=False))
        session.extract(timecode)  # a frame range's first frame: keeps the static meshes
        cached = time_s(lambda: session.extract(timecode))  # and its next frames: not read again
        timing.upload()
        graph = timing.graph(pl)
        runs = timing.run(graph, frames)
    log.take_warnings()
    triangles = sum(m.indices.shape[0] for m in scene.meshes)
    return {"stage": path.name, "meshes": len(scene.meshes), "triangles": scene.triangle_count,
            "stage_open_ms": timing.ms["stage_open"], "extract_ms": timing.ms["extract"],
            "extract_triangles_per_s": triangles / max(timing.ms["extract"] / 1000, 1e-9),
            "reextract_ms": warm * 1000,
            "reextract_triangles_per_s": triangles / max(warm, 1e-9),
            # the triangles drawn (instances times theirs): what issue 21's target counts per stage
            "extract_drawn_Mtri_per_s": scene.triangle_count / max(timing.ms["extract"], 1e-6) / 1e3,
            "static_reread_ms": cached * 1000,
            "upload_ms": timing.ms["upload"],
            "gbuffer_ms": statistics.median(r["gbuffer"] for r in runs),
            "frame_ms": statistics.median(sum(r.values()) for r in runs)}


def scene_benchmark(res: str, frames: int, json_path: str | None) -> list[dict]:
    with tempfile.TemporaryDirectory() as tmp:
        stages = build_stages(Path(tmp))
        results = [_measure(p, res, frames) for p in stages]
    many, inst, merged = results
    summary = {"extract_Mtri_per_s": many["extract_triangles_per_s"] / 1e6,
               "reextract_Mtri_per_s": many["reextract_triangles_per_s"] / 1e6,
               "instanced_over_merged_gbuffer": inst["gbuffer_ms"] / merged["gbuffer_ms"],
               "extract_drawn_Mtri_per_s_by_stage": {r["stage"]: r["extract_drawn_Mtri_per_s"]
                                                     for r in results},
               "extract_target_Mtri_per_s": EXTRACT_TARGET}
    console = Console(width=140)
    console.print(f"bench scene at {res}, median of {frames} frames")
    table = Table()
    for col in ("stage", "meshes", "triangles", "open ms", "extract ms", "again ms", "static ms",
                "upload ms", "gbuffer ms", "frame ms"):
        table.add_column(col, justify="right")
    for r in results:
        table.add_row(r["stage"], str(r["meshes"]), f"{r['triangles']:,}", f"{r['stage_open_ms']:.0f}",
                      f"{r['extract_ms']:.0f}", f"{r['reextract_ms']:.0f}",
                      f"{r['static_reread_ms']:.0f}", f"{r['upload_ms']:.0f}",
                      f"{r['gbuffer_ms']:.1f}",
                      f"{r['frame_ms']:.1f}")
    console.print(table)
    console.print(f"extraction: {summary['extract_Mtri_per_s']:.1f} M triangles/s first, "
                  f"{summary['reextract_Mtri_per_s']:.1f} again; "
                  f"instanced / one mesh G-buffer time: {summary['instanced_over_merged_gbuffer']:.2f} "
                  "(target <= 3)")
    console.print("first read of the drawn triangles, per stage (target >= "
                  f"{EXTRACT_TARGET:g} M/s): " + ", ".join(
                      f"{stage} {rate:.1f} M/s ({'met' if rate >= EXTRACT_TARGET else 'not met'})"
                      for stage, rate in summary["extract_drawn_Mtri_per_s_by_stage"].items()))
    out = results + [{"summary": summary}]
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(out, indent=2))
    return out
