"""`usdrender bench frame`: per-pass milliseconds (median of several frames after a warm-up),
G-buffer bytes per pixel and peak resident memory, as a table and as JSON."""

from __future__ import annotations

import json
import resource
import statistics
from pathlib import Path

from rich.console import Console
from rich.table import Table

from usdrender.bench.dome_cost import describe as describe_domes
from usdrender.bench.dome_cost import describe_occlusion, dome_cost, occlusion_cost
from usdrender.bench.ids_cost import describe as describe_ids
from usdrender.bench.ids_cost import ids_cost
from usdrender.bench.indirect_cost import describe_indirect, indirect_cost, with_occlusion
from usdrender.bench.motion_cost import describe as describe_motion
from usdrender.bench.motion_cost import motion_cost
from usdrender.bench.texture_code import describe as describe_texture_code
from usdrender.bench.texture_code import texture_code_cost
from usdrender.resources import shader_dir

DEFAULT_STAGE = "scenes/default.usda"


def _peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


POST_PASSES = ("ssao", "ssr", "bloom")
BASE_PASSES = ("gbuffer", "lighting")


def post_ratio(per_pass: dict[str, float]) -> float | None:
    """(ssao + ssr + bloom) / (gbuffer + lighting), the post-processing budget (target <= 1.5)."""
    if not all(name in per_pass for name in POST_PASSES + BASE_PASSES):
        return None
    return sum(per_pass[n] for n in POST_PASSES) / sum(per_pass[n] for n in BASE_PASSES)


def lighting_cost(per_pass: dict[str, float]) -> dict | None:
    """The lighting pass with the shadow mask it reads (the shadows it filtered in its light
    loop before the mask was a pass) against the G-buffer pass: the issue's lighting ratio
    (targets 3 x on the default scene, 4 x on the shadowed one)."""
    if "lighting" not in per_pass or not per_pass.get("gbuffer"):
        return None
    mask = per_pass.get("shadow_mask", 0.0)
    return {"lighting_ms": per_pass["lighting"], "shadow_mask_ms": mask, "gbuffer_ms": per_pass["gbuffer"],
            "lighting_over_gbuffer": (per_pass["lighting"] + mask) / per_pass["gbuffer"]}


def shadow_cost(graph, runs: list[dict], shadow_ms: list[float]) -> dict | None:
    """The shadows pass (the shadow maps' rendering) against the G-buffer pass, per frame of
    one run (None without maps). Each timed frame re-renders the maps (as a moving camera
    would)."""
    if not shadow_ms or "gbuffer" not in runs[0]:
        return None
    gbuffer = statistics.median(r["gbuffer"] for r in runs)
    maps = statistics.median(shadow_ms)
    stats = graph.stats.get("shadows", {})
    return {"shadow_maps_ms": maps, "gbuffer_ms": gbuffer,
            "shadow_ratio": maps / gbuffer if gbuffer > 0 else None,
            "shadowed": stats.get("shadowed"), "maps": stats.get("maps"),
            # what the maps cost: texels filled (depth only), and the caster instances drawn
            # of every caster in every map
            "texels": stats.get("texels"), "caster_instances": stats.get("caster_instances"),
            "caster_instances_unculled": stats.get("caster_instances_unculled")}


def frame_benchmark(stage: str | None, pipeline: str | None, res: str, frames: int,
                    json_path: str | None, shadowed: bool = False, ids: bool = False,
                    motion: bool = False, glass: bool = False) -> dict:
    """``shadowed``: the shadowed bench scene (usdrender.bench.shadowed_stage) instead of ``stage``;
    ``glass``: the default scene behind glass panes (usdrender.bench.glass_stage);
    ``ids``: also what the ID and Cryptomatte AOVs cost (usdrender.bench.ids_cost); ``motion``:
    what the motion AOV costs (usdrender.bench.motion_cost)."""
    import tempfile

    from usdrender.bench import glass_stage, shadowed_stage

    if (shadowed or glass) and (stage or (shadowed and glass)):
        from usdrender.errors import InputError

        raise InputError(f"--{'shadowed' if shadowed else 'glass'} renders its own scene: leave out "
                         f"{'--stage' if stage else '--glass'}")
    if glass:
        with tempfile.TemporaryDirectory() as folder:
            return _frame_benchmark(str(glass_stage.write_stage(Path(folder))), pipeline, res, frames,
                                    json_path, [], ids)
    if shadowed:
        from usdrender.pipeline import load_pipeline

        names = [p.name for p in load_pipeline(pipeline, [], res).passes]
        with tempfile.TemporaryDirectory() as folder:
            path = shadowed_stage.write_stage(Path(folder))
            return _frame_benchmark(str(path), pipeline, res, frames, json_path,
                                    shadowed_stage.pipeline_overrides(names), ids, motion)
    return _frame_benchmark(stage, pipeline, res, frames, json_path, [], ids, motion)


def _frame_benchmark(stage: str | None, pipeline: str | None, res: str, frames: int,
                     json_path: str | None, overrides: list[str], ids: bool = False,
                     motion: bool = False) -> dict:
    from usdrender import log
    from usdrender.pipeline import load_pipeline
    from usdrender.session import RenderSession
    from usdrender.timed_frames import TimedFrames

    stage = stage or str(shader_dir().parent / DEFAULT_STAGE)
    pl = load_pipeline(pipeline, overrides, res)
    with RenderSession() as session:
        timing = TimedFrames(session)
        scene = timing.load(stage)
        graph = timing.graph(pl)
        width, height = graph.size
        # each timed frame makes its shadow maps anew, as a moving camera would
        runs = timing.run(graph, frames, before=graph.host.persistent.invalidate)
        per_pass = {name: statistics.median(r[name] for r in runs) for name in runs[0]}
        has_maps = graph.stats.get("shadows", {}).get("maps")
        shadow_ms = [r["shadows"] for r in runs if "shadows" in r] if has_maps else []
        shadows = shadow_cost(graph, runs, shadow_ms)
        domes = dome_cost(graph, frames)  # the shading pass again, domes on and off
        occlusion = occlusion_cost(graph, runs, frames)  # and the domes' occlusion on and off
        indirect = indirect_cost(graph, runs, frames)  # and the indirect light on and off
        texture_code = texture_code_cost(graph, frames)  # the G-buffer pass, three ways
        timing.release(graph)
        id_aovs = ids_cost(timing, pl, frames, per_pass) if ids else None
        motion_aov = motion_cost(timing, pl, frames, per_pass) if motion else None
        result = {
            "benchmark": "frame",
            "stage": stage,
            "pipeline": pl.source,
            "width": width,
            "height": height,
            "frames": frames,
            "triangles": scene.triangle_count,
            "lights": len(scene.lights),
            "extract_ms": timing.ms["stage_open"] + timing.ms["extract"],
            "pass_ms": per_pass,
            "total_ms": sum(per_pass.values()),
            "post_ratio": post_ratio(per_pass),
            "lighting": lighting_cost(per_pass),
            "domes": domes,
            "dome_occlusion": occlusion,
            "indirect": indirect,
            "occlusion_and_indirect_gbuffer_ratio": with_occlusion(indirect, occlusion),
            "shadows": shadows,
            "texture_code": texture_code,
            "ids": id_aovs,
            "motion": motion_aov,
            "gbuffer_bytes_per_pixel": graph.stats.get("gbuffer_bytes_per_pixel"),
            "peak_rss_mib": _peak_rss_mib(),
            "gl_renderer": session.renderer,
        }
    log.take_warnings()

    console = Console(width=140)
    console.print(f"bench frame: {Path(stage).name} through {Path(pl.source).name} at "
                  f"{width}x{height}, median of {frames} frames after a warm-up")
    table = Table()
    table.add_column("pass")
    table.add_column("ms", justify="right")
    for name, ms in per_pass.items():
        table.add_row(name, f"{ms:.1f}")
    table.add_row("total", f"{result['total_ms']:.1f}")
    console.print(table)
    if result["post_ratio"] is not None:
        console.print(f"ssao + ssr + bloom = {result['post_ratio']:.2f} x (gbuffer + lighting)")
    if result["lighting"]:
        c = result["lighting"]
        console.print(f"lighting {c['lighting_ms']:.1f} + shadow mask {c['shadow_mask_ms']:.1f} ms = "
                      f"{c['lighting_over_gbuffer']:.2f} x the gbuffer pass", soft_wrap=True)
    if shadows and shadows["shadow_ratio"] is not None:
        console.print(f"shadow maps ({shadows['maps']} for {shadows['shadowed']} lights): "
                      f"{shadows['shadow_maps_ms']:.1f} ms = {shadows['shadow_ratio']:.2f} x the "
                      f"gbuffer pass's {shadows['gbuffer_ms']:.1f} ms (the shadows pass; "
                      f"{shadows['texels'] / 1e6:.1f} M texels, depth only)",
                      soft_wrap=True)
    if texture_code and texture_code["variants_ratio"] is not None:
        console.print(describe_texture_code(texture_code), soft_wrap=True)
    if domes and domes["dome_ratio"] is not None:
        console.print(describe_domes(domes), soft_wrap=True)
    if occlusion:
        console.print(describe_occlusion(occlusion), soft_wrap=True)
    if indirect:
        console.print(describe_indirect(indirect, result["occlusion_and_indirect_gbuffer_ratio"]),
                      soft_wrap=True)
    if id_aovs and id_aovs["ids_ratio"] is not None:
        console.print(describe_ids(id_aovs), soft_wrap=True)
    if motion_aov and motion_aov["motion_ratio"] is not None:
        console.print(describe_motion(motion_aov), soft_wrap=True)
    gbuffer = result["gbuffer_bytes_per_pixel"]
    layout = f"{gbuffer} bytes/pixel" if gbuffer else "none (forward)"
    console.print(f"G-buffer: {layout}; peak RSS "
                  f"{result['peak_rss_mib']:.0f} MiB; {result['gl_renderer']}", soft_wrap=True)
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps([result], indent=2))
    return result
