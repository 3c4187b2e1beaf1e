"""`usdrender render`: stage + pipeline -> EXR AOVs, beauty.exr, beauty.png and render.json,
for one time code or a frame range (one render session: one GL context, one scene upload and
one graph for all frames). Orchestration only: the session, graph and writers do the work."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

from usdrender import __version__, log
from usdrender.errors import InputError
from usdrender.frames import frame_suffix, parse_frames
from usdrender.output.colour import ColourManager
from usdrender.output.files import Staging, check_output_dir
from usdrender.output.writer import AovWriter
from usdrender.pipeline import load_pipeline
from usdrender.plan import check_memory, make_plan, parse_variant, strict_check


@dataclass
class RenderRequest:
    stage: str
    pipeline: str | None = None
    outdir: str = "out"
    camera: str | None = None
    resolution: str | None = None
    time: float | None = None
    frames: str | None = None  # usdrecord frame spec; files get frame numbers
    frame_padding: int = 4
    headlight: bool = False
    overrides: list[str] = field(default_factory=list)
    display: str | None = None
    view: str | None = None
    purposes: tuple[str, ...] | None = None  # None: RenderSettings includedPurposes, else default+render
    load_payloads: bool = True
    settings: str | None = None  # RenderSettings prim; None: the stage's renderSettingsPrimPath
    conform: str | None = None  # UsdRender aspectRatioConformPolicy; None: settings, else expand
    variants: list[str] = field(default_factory=list)  # "/Prim:set=value"
    strict: bool = False


def render(req: RenderRequest) -> dict:
    from usdrender.session import RenderSession

    log.begin_render()
    overrides = list(req.overrides)
    if req.display:
        overrides.append(f"colour.display={req.display}")
    if req.view:
        overrides.append(f"colour.view={req.view}")
    pipeline = load_pipeline(req.pipeline, overrides, req.resolution)
    ssaa = pipeline.spec.ssaa
    check_memory(pipeline, pipeline.spec.resolution[0] * ssaa, pipeline.spec.resolution[1] * ssaa)
    variants = [parse_variant(v) for v in req.variants]
    times = parse_frames(req.frames) if req.frames else None
    outdir = check_output_dir(Path(req.outdir))
    colour = ColourManager(pipeline.spec.colour, tone_mapped=pipeline.tone_maps)

    from pxr import Usd

    from usdrender.scene import resolve_time
    from usdrender.scene.camera import CONFORM_POLICIES
    from usdrender.scene.render_settings import bind_vars

    if req.conform is not None and req.conform not in CONFORM_POLICIES:
        raise InputError(f"--conform {req.conform}: expected one of {', '.join(CONFORM_POLICIES)}")
    with RenderSession() as session:
        session.precompile(pipeline)
        t0 = time.perf_counter()
        stage = session.open_stage(req.stage, req.load_payloads, variants)
        t_open = time.perf_counter()
        timecodes = [Usd.TimeCode(t) for t in times] if times else [resolve_time(stage, req.time)]
        plan = make_plan(req, pipeline, stage, timecodes[0])
        bind_vars(plan.products, pipeline.wire().offered())

        def extract(timecode):
            scene = session.extract(timecode, camera=plan.camera, force_headlight=req.headlight,
                                    purposes=plan.purposes)
            strict_check(req.strict)
            return scene

        scene = extract(timecodes[0])
        t_extract = time.perf_counter()
        # GL only from here on: everything above can fail on bad input without a context.
        from usdrender.gpu.scene_buffers import camera_data

        uploaded = session.upload(scene)
        session.ctx.finish()
        t_upload = time.perf_counter()
        # with SSAA every pass runs at ssaa x the output resolution; AOVs are resolved on readback
        size = plan.width * ssaa, plan.height * ssaa
        graph = session.graph(pipeline, size, colour)
        names = list(dict.fromkeys(pipeline.spec.aovs + [
            n for n in ("beauty", "display") if graph.aov_owner(n) is not None]))
        records = []
        with Staging(outdir) as staging:
            writer = AovWriter(staging, pipeline, colour, session.renderer, req.stage, ssaa)
            for i, timecode in enumerate(timecodes):
                extract_ms = (t_extract - t_open) * 1000
                if i > 0:
                    start = time.perf_counter()
                    scene = extract(timecode)
                    extract_ms = (time.perf_counter() - start) * 1000
                    uploaded = session.upload(scene)
                graph.camera = camera_data(scene, *size, plan.pixel_aspect, plan.conform)
                timings = graph.execute()
                if plan.products:
                    # $F of a single render is its time code, or frame 1 at the default time
                    number = 1.0 if timecode.IsDefault() else timecode.GetValue()
                    files = writer.write_products(graph, plan.products, scene.camera.path, number,
                                                  req.frame_padding, numbered=bool(times))
                else:
                    suffix = f".{frame_suffix(timecode.GetValue(), req.frame_padding)}" if times else ""
                    files = writer.write(graph, names, scene.camera.path, suffix)
                records.append({"time": scene.metadata["time"], "files": files,
                                "camera": _camera_record(scene, graph.camera),
                                "timings_ms": {"extract": extract_ms, "passes": timings},
                                "uploaded": uploaded})
            manifest = _manifest(req, pipeline, graph, scene, colour, session.renderer, records,
                                 (t_open - t0) * 1000, (t_upload - t_extract) * 1000,
                                 plan.width, plan.height)
            if plan.settings:
                manifest["render_settings"] = {"path": plan.settings.path, "conform": plan.conform,
                                               "pixel_aspect": plan.pixel_aspect,
                                               "products": [p.name for p in plan.products]}
            with open(staging.temp_path("render.json"), "w") as fh:
                json.dump(manifest, fh, indent=2)
            staging.commit()
    return manifest


def _camera_record(scene, cam) -> dict:
    return {"path": scene.camera.path, "projection": scene.camera.projection,
            "focal_length": scene.camera.focal_length,
            "clipping_range": [scene.camera.near, scene.camera.far],
            "world_to_camera": cam.view.T.tolist()}


def _manifest(req, pipeline, graph, scene, colour, renderer, records, open_ms, upload_ms,
              width, height) -> dict:
    first = records[0]
    manifest = {
        "usdrender": __version__,
        "stage": req.stage,
        "time": first["time"],
        "pipeline": {"source": pipeline.source, "digest": pipeline.digest,
                     "passes": [p.name for p in pipeline.passes],
                     "culled": [n.name for n in graph.wiring.nodes if n.culled]},
        "resolution": [width, height],
        "ssaa": pipeline.spec.ssaa,
        "camera": first["camera"],
        "scene": {"meshes": len(scene.meshes), "triangles": scene.triangle_count,
                  "materials": sum(not m.is_fallback for m in scene.materials), "lights": len(scene.lights),
                  "up_axis": scene.metadata["up_axis"],
                  "meters_per_unit": scene.metadata["meters_per_unit"],
                  "purposes": scene.metadata["purposes"]},
        "colour": colour.describe(),
        "gl_renderer": renderer,
        "timings_ms": {"stage_open": open_ms, "extract": first["timings_ms"]["extract"],
                       "upload": upload_ms, "passes": first["timings_ms"]["passes"]},
        "stats": graph.stats,
        "files": [f for r in records for f in r["files"]] + [{"file": "render.json"}],
        "warnings": log.take_warnings(),
    }
    if req.frames:
        manifest["frames"] = records
    return manifest
