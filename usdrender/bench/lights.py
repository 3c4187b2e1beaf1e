"""`usdrender bench lights`: the lighting modes and the forward pass on the many-lights scene,
against the floor of any culling scheme (a full-screen pass shading exactly round(k_mean)
lights at every covered pixel, k_mean being the mean number of lights that reach one), and
against the same field with every light a point (the cost of an area light per light and
pixel against a point's)."""

from __future__ import annotations

import json
import os
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from usdrender.bench.many_lights import BYTES_PER_LIGHT
from usdrender.errors import InputError

MODES = ("forward", "fullscreen", "volumes", "tiled", "clustered")
UNCULLED = ("forward", "fullscreen")
MAX_LIGHTS = 2_000_000  # 122 MiB in each of the two light buffers: under the 128 MiB limit
SLOW_FRAME_S = 4.0  # a warm-up slower than this is followed by one timed frame, not several


def parse_counts(text: str) -> list[int]:
    try:
        counts = [int(c) for c in text.split(",") if c.strip()]
    except ValueError:
        raise InputError(f"--count {text}: expected comma-separated integers") from None
    if not counts or min(counts) < 1:
        raise InputError(f"--count {text}: light counts must be at least 1")
    have = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    for n in counts:
        if n > MAX_LIGHTS or n * BYTES_PER_LIGHT > have * 0.5:
            raise InputError(f"--count {n}: too many lights for memory (at most {MAX_LIGHTS:,}, "
                             f"{BYTES_PER_LIGHT} bytes each on the GPU and host)")
    return counts


def parse_modes(text: str) -> list[str]:
    modes = [m.strip() for m in text.split(",") if m.strip()]
    bad = [m for m in modes if m not in MODES]
    if bad or not modes:
        raise InputError(f"--modes {text}: expected some of {', '.join(MODES)}")
    return modes


class LightingRig:
    """One scene on one context at one size, in a render session: G-buffer + lighting (any
    mode) or forward graphs built from code."""

    def __init__(self, ctx, scene, width: int, height: int):
        from usdrender.session import RenderSession
        from usdrender.timed_frames import TimedFrames

        self.ctx = ctx
        self.session = RenderSession(ctx)
        self.timing = TimedFrames(self.session)
        self.timing.upload(scene)
        self.size = width, height
        self.stats: dict = {}

    @property
    def gpu(self):
        return self.session.gpu_scene

    @property
    def camera(self):
        return self.timing.camera(self.size)

    def graph(self, mode: str, **params):
        from usdrender.passes.forward import ForwardPass
        from usdrender.passes.gbuffer import GBufferPass
        from usdrender.passes.lighting import LightingPass
        from usdrender.pipeline import Pipeline

        if mode == "forward":
            passes = [ForwardPass(ForwardPass.Params(**params))]
        else:
            # every pixel's own loop (unless asked): the modes and forward are compared pixel by
            # pixel, and a light's cost per pixel is what the benchmark measures
            params = {"shading_rate": "full", **params}
            passes = [GBufferPass(GBufferPass.Params()),
                      LightingPass(LightingPass.Params(mode=mode, **params))]
        pipeline = Pipeline.build(passes, ["lighting"], f"<bench {mode}>", self.size)
        # no colour transform: the graph ends at the lighting pass
        graph = self.timing.graph(pipeline, self.size, aovs=["lighting"], colour=False)
        self.stats = graph.stats
        return graph

    def image(self, mode: str, **params) -> np.ndarray:
        """The lighting result (H x W x 4, float32) of one frame in one mode."""
        graph = self.graph(mode, **params)
        graph.execute()
        out = graph.read_aov("lighting").pixels
        self.release_graph(graph)
        return out

    def release_graph(self, graph) -> None:
        self.timing.release(graph)

    def release(self) -> None:
        self.session.close()


def lights_per_pixel(rig: LightingRig, graph, refined: bool = False) -> np.ndarray:
    """Per covered pixel, how many lights reach it (from the tiled lists, tested per pixel), or
    with ``refined`` how many of its block's list reach it and lie in front of its tangent
    plane (all a block list must hold; without facing culling, those that reach)."""
    from usdrender.gpu.textures import read_texture

    ctx, io = rig.ctx, graph.contexts["lighting"]
    lighting = graph.instance("lighting")
    target = ctx.texture(rig.size, 4, dtype="f4")
    fbo = ctx.framebuffer(color_attachments=[target])
    prog = lighting.lists_program(io, COUNT_ONLY=1, REFINED=int(refined))
    lighting.shade(io, prog, fbo)
    counts = read_texture(target)
    for obj in (fbo, target):
        obj.release()
    return counts[..., 0][counts[..., 3] > 0]


class Floor:
    """A full-screen pass shading the first k sphere lights with an unbounded range at every
    covered pixel (and the distant lights, as every mode does): the tiled and clustered
    shader with its per-pixel tests taken out (FLOOR), the cost floor of any culling scheme."""

    def __init__(self, rig: LightingRig, k: int):
        from usdrender.gpu.scene_buffers import LIGHT_ROW, pack_lights, split_light_rows

        self.rig = rig
        self.graph = rig.graph("tiled")  # its own G-buffer, whatever the mode timed beside it
        self.graph.execute()
        self.io = self.graph.contexts["lighting"]
        self.lighting = self.graph.instance("lighting")
        gpu = rig.gpu
        rows = pack_lights(gpu.scene)
        spheres = rows[gpu.distant_count:]
        picked = spheres[np.arange(k) % max(len(spheres), 1)] if k else spheres[:0]
        chosen = np.concatenate([rows[:gpu.distant_count], picked]) if len(rows) else rows
        hot, detail = split_light_rows(chosen if len(chosen) else np.zeros((1, LIGHT_ROW), np.float32))
        self.lights, self.details = rig.ctx.buffer(hot), rig.ctx.buffer(detail)
        self.count = gpu.distant_count + k
        self.lighting.grid.fill_every_cell(np.arange(gpu.distant_count, self.count))
        self.program = self.lighting.lists_program(self.io, FLOOR=1)
        self.run()  # warm-up: llvmpipe compiles a shader variant at its first draw

    def run(self) -> float:
        """One frame of the floor, in ms."""
        gpu, lighting, ctx = self.rig.gpu, self.lighting, self.rig.ctx
        real = gpu.lights, gpu.light_details, gpu.light_count, lighting.params.cutoff
        gpu.lights, gpu.light_details, gpu.light_count = self.lights, self.details, self.count
        lighting.params.cutoff = 1e-30  # every light reaches every pixel, the window is 1
        try:
            ctx.finish()
            t0 = time.perf_counter()
            lighting.shade(self.io, self.program)
            ctx.finish()
            return (time.perf_counter() - t0) * 1000.0
        finally:
            gpu.lights, gpu.light_details, gpu.light_count, lighting.params.cutoff = real

    def release(self) -> None:
        self.lights.release()
        self.details.release()
        self.rig.release_graph(self.graph)


@dataclass
class Record:
    mode: str
    lights: int
    width: int
    height: int
    gbuffer_ms: float
    lighting_ms: float
    total_ms: float
    k_mean: float
    ideal_ms: float
    frames: int
    list_entries: int | None = None
    kinds: str = "sphere"
    # the same field and mode under point lights (many_lights.as_point_lights), timed frame
    # by frame beside it, and the cost per light and pixel against theirs:
    # (lighting_ms / k_mean) / (point_lighting_ms / point_k_mean)
    point_lighting_ms: float | None = None
    point_k_mean: float | None = None
    area_vs_point: float | None = None


def time_mode(rig: LightingRig, mode: str, frames: int, floor: Floor,
              points: LightingRig | None = None) -> dict:
    """Medians over timed frames after a warm-up; each frame is followed by a frame of the
    floor and, with ``points`` (the same field under point lights), by a frame of that rig in
    the same mode, so that ratios to both hold on a machine whose load changes."""
    graph = rig.graph(mode)
    point_graph = points.graph(mode) if points is not None else None
    name = "forward" if mode == "forward" else "lighting"
    if rig.timing.warm(graph) > SLOW_FRAME_S:  # shader compilation, first-touch allocation
        frames = 1
    if point_graph is not None:
        points.timing.warm(point_graph)
    floors: list[float] = []
    point_runs: list[dict[str, float]] = []

    def after() -> None:
        floors.append(floor.run())
        if point_graph is not None:
            point_runs.append(point_graph.execute())

    runs = rig.timing.timed(graph, frames, after=after)
    grid = getattr(graph.passes[-1], "grid", None)
    entries = grid.shaded_entries() if grid is not None else None
    rig.release_graph(graph)
    if point_graph is not None:
        points.release_graph(point_graph)
    return {"gbuffer_ms": statistics.median(r.get("gbuffer", 0.0) for r in runs),
            "lighting_ms": statistics.median(r[name] for r in runs),
            "ideal_ms": statistics.median(floors), "frames": frames, "list_entries": entries,
            "point_lighting_ms": statistics.median(r[name] for r in point_runs) if point_runs else None}


def per_light_and_pixel(ms: float, k_mean: float, point_ms: float | None,
                        point_k_mean: float) -> float | None:
    """A mode's lighting time per (pixel, light) pair it shades over the same under point
    lights: what an area light costs against a point, per light and pixel."""
    if point_ms is None or not (ms > 0 and k_mean > 0 and point_ms > 0 and point_k_mean > 0):
        return None
    return (ms / k_mean) / (point_ms / point_k_mean)


def mean_lights_per_pixel(rig: LightingRig) -> float:
    """k_mean: the lights that reach a covered pixel, on average (the tiled lists, per pixel)."""
    graph = rig.graph("tiled")
    graph.execute()
    counts = lights_per_pixel(rig, graph)
    rig.release_graph(graph)
    return float(counts.mean()) if counts.size else 0.0


def lights_benchmark(counts: str, modes: str, res: str, frames: int, json_path: str | None,
                     seed: int, save: str | None, skip_unculled_above: int,
                     kinds: str = "sphere") -> list[dict]:
    from rich.console import Console

    from usdrender import log
    from usdrender.bench.many_lights import as_point_lights, light_field, parse_kinds, save_usda
    from usdrender.gpu.context import create_context, renderer_string
    from usdrender.pipeline import parse_resolution

    light_counts, mode_list, kind_list = parse_counts(counts), parse_modes(modes), parse_kinds(kinds)
    try:
        width, height = parse_resolution(res)
    except ValueError as exc:
        raise InputError(f"--res {res}: {exc}") from None
    console = Console(width=150)
    if save:
        scene = light_field(light_counts[0], seed, kinds=kind_list)
        save_usda(scene, save)
        console.print(f"saved {save}: {scene.triangle_count:,} triangles, {len(scene.lights):,} lights")
    ctx = create_context()
    records: list[Record] = []
    skipped: list[str] = []
    for n in light_counts:
        rig = LightingRig(ctx, light_field(n, seed, kinds=kind_list), width, height)
        k_mean = mean_lights_per_pixel(rig)
        points = LightingRig(ctx, as_point_lights(light_field(n, seed, kinds=kind_list)), width, height)
        point_k_mean = mean_lights_per_pixel(points)
        floor = Floor(rig, round(k_mean))
        for mode in mode_list:
            if mode in UNCULLED and n > skip_unculled_above:
                skipped.append(f"{mode} at {n:,} lights")
                continue
            t = time_mode(rig, mode, frames, floor, points)
            ratio = per_light_and_pixel(t["lighting_ms"], k_mean, t["point_lighting_ms"], point_k_mean)
            records.append(Record(mode, n, width, height, t["gbuffer_ms"], t["lighting_ms"],
                                  t["gbuffer_ms"] + t["lighting_ms"], k_mean, t["ideal_ms"],
                                  t["frames"], t["list_entries"], ",".join(kind_list),
                                  t["point_lighting_ms"], point_k_mean, ratio))
            console.print(f"  {mode:>10} {n:>7,} lights: {t['lighting_ms']:9.1f} ms "
                          f"(k_mean {k_mean:.2f}, floor {t['ideal_ms']:.1f} ms; points "
                          f"{t['point_lighting_ms']:.1f} ms, k_mean {point_k_mean:.2f})")
        floor.release()
        points.release()
        rig.release()
    renderer = renderer_string(ctx)
    ctx.release()
    log.take_warnings()
    _print_table(console, records, width, height, frames, renderer, skipped, skip_unculled_above)
    out = [vars(r) for r in records]
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(out, indent=2))
    return out


def _print_table(console, records: list[Record], width: int, height: int, frames: int,
                 renderer: str, skipped: list[str], limit: int) -> None:
    from rich.table import Table

    kinds = sorted({r.kinds for r in records})
    console.print(f"bench lights at {width}x{height}, {' / '.join(kinds) or 'sphere'} lights: "
                  f"lighting pass alone, median of {frames} "
                  f"frames after a warm-up (1 frame where the warm-up took over {SLOW_FRAME_S:.0f} s); "
                  f"{renderer}", soft_wrap=True)
    table = Table()
    for col in ("mode", "lights", "G-buffer ms", "lighting ms", "total ms", "k_mean", "floor ms",
                "÷ floor", "forward ÷", "points ms", "÷ point"):
        table.add_column(col, justify="left" if col == "mode" else "right")
    forward = {r.lights: r.lighting_ms for r in records if r.mode == "forward"}
    for r in records:
        vs_forward = forward.get(r.lights)
        table.add_row(r.mode, f"{r.lights:,}", f"{r.gbuffer_ms:.1f}", f"{r.lighting_ms:.1f}",
                      f"{r.total_ms:.1f}", f"{r.k_mean:.2f}", f"{r.ideal_ms:.1f}",
                      f"{r.lighting_ms / r.ideal_ms:.2f}" if r.ideal_ms > 0 else "-",
                      f"{vs_forward / r.lighting_ms:.0f}" if vs_forward and r.mode != "forward" else "",
                      f"{r.point_lighting_ms:.1f}" if r.point_lighting_ms is not None else "-",
                      f"{r.area_vs_point:.2f}" if r.area_vs_point is not None else "-")
    console.print(table)
    console.print("÷ point: the lighting pass's time per (pixel, light) pair it shades (ms ÷ k_mean) "
                  "over the same on the field with every light a point where it was (points ms, "
                  "timed frame by frame beside it): an area light's cost against a point's",
                  soft_wrap=True)
    if skipped:
        console.print(f"skipped (loops over every light, over {limit:,} lights they take minutes "
                      f"a frame): {', '.join(skipped)}", soft_wrap=True)
