"""`usdrender render`: stage + pipeline -> EXR AOVs, beauty.exr, beauty.png and render.json,
for one time code or a frame range (one GL context and one scene upload for all frames)."""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from usdrender import __version__, log, signals
from usdrender.errors import InputError
from usdrender.frames import expand_frame_tokens, frame_suffix, parse_frames
from usdrender.output.colour import ColourManager
from usdrender.output.files import Staging, check_output_dir, remove_stale_partials
from usdrender.output.images import write_exr, write_png
from usdrender.output.paths import plan_outputs, render_outputs
from usdrender.output.supersample import resolve
from usdrender.pipeline import Pipeline, load_pipeline

# What a pixel costs beyond the pass targets: readback and conversion copies of the AOVs.
READBACK_BYTES_PER_PIXEL = 96
COLOUR_AOVS = {"beauty", "lighting", "albedo", "ssr", "transparent", "bloom"}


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
    allow_absolute_products: bool = False  # RenderProducts may name files outside outdir


def _ndc_matrix() -> np.ndarray:
    """Clip space to RenderMan/OIIO NDC: [0, 1] with (0, 0) at the top-left."""
    return np.array([[0.5, 0, 0, 0.5], [0, -0.5, 0, 0.5], [0, 0, 1, 0], [0, 0, 0, 1]])


def check_memory(pipeline: Pipeline, width: int, height: int) -> None:
    from usdrender.graph import resource_bytes

    need = resource_bytes(pipeline.passes, width, height) + READBACK_BYTES_PER_PIXEL * width * height
    try:
        have = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError):
        return
    if need > have * 0.75:
        raise InputError(f"resolution {width}x{height} needs about {need / 2**30:.1f} GiB, more "
                         f"than this machine can give ({have / 2**30:.1f} GiB)")


def parse_variant(text: str) -> tuple[str, str, str]:
    path, sep, rest = text.partition(":")
    vset, eq, value = rest.partition("=")
    if not (sep and eq and path.startswith("/") and vset and value):
        raise InputError(f"--variant {text}: expected /Prim/Path:variantSet=variant")
    return path, vset, value


def _strict_check(strict: bool) -> None:
    problems = log.bad_input_warnings()
    if strict and problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise InputError(f"--strict: {problems[0]}{more}")


class _Writer:
    """Writes one frame's AOVs into the staging folder and lists them."""

    def __init__(self, staging: Staging, pipeline: Pipeline, colour: ColourManager, renderer: str,
                 stage: str, ssaa: int = 1):
        self.staging, self.pipeline, self.colour = staging, pipeline, colour
        self.renderer, self.stage, self.ssaa = renderer, stage, ssaa

    def read(self, graph, name: str):
        return resolve(graph.read_aov(name), self.ssaa)

    def metadata(self, graph, camera_path: str) -> dict:
        cam = graph.frame.camera
        return {
            "worldtocamera": cam.view.T,
            "worldtoNDC": (_ndc_matrix() @ cam.view_projection).T,
            "Software": f"usdrender {__version__}",
            "usdrender:stage": self.stage,
            "usdrender:camera": camera_path,
            "usdrender:renderer": self.renderer,
        }

    def write(self, graph, names: list[str], camera_path: str, suffix: str) -> list[dict]:
        metadata = self.metadata(graph, camera_path)
        spec = self.pipeline.spec.output
        written = []
        for name in names:
            aov = self.read(graph, name)
            if aov.precision == "uint8":
                filename = f"beauty{suffix}.png"
                write_png(self.staging.temp_path(filename), aov.pixels,
                          {"Software": f"usdrender {__version__}", **self.colour.png_metadata()})
            else:
                filename = f"{name}{suffix}.exr"
                precision = "float" if aov.precision == "float" else spec.exr_precision
                extra = {"oiio:ColorSpace": self.colour.working_space} if name in COLOUR_AOVS else {}
                write_exr(self.staging.temp_path(filename), aov.pixels, aov.channels, precision,
                          spec.compression, {**metadata, **extra})
            written.append({"aov": name, "file": filename, "channels": list(aov.channels)})
        return written


    def write_products(self, graph, products, camera_path: str, frame: float, padding: int,
                       numbered: bool) -> list[dict]:
        """One file per RenderProduct, its channels the product's ordered vars."""
        written = []
        for product in products:
            name = expand_frame_tokens(product.name, frame, padding, numbered)
            available = [v for v in product.vars if graph.aov_owner(v.aov) is not None]
            for var in product.vars:
                if var not in available:
                    log.warn(f"{product.path}: the pipeline writes no {var.aov!r} for RenderVar "
                             f"{var.name}; skipped")
            if not available:
                continue
            if Path(name).suffix.lower() in (".png", ".jpg", ".jpeg", ".tif", ".tiff"):
                aov = self.read(graph, "display")
                write_png(self.staging.temp_path(name), aov.pixels, self.colour.png_metadata())
                written.append({"product": product.path, "file": name, "channels": ["R", "G", "B"]})
                continue
            pixels, channels = [], []
            for var in available:
                aov = self.read(graph, var.aov)
                prefix = var.name + "." if (channels and aov.channels[0] in ("R", "A")) else ""
                names = [prefix + c for c in aov.channels]
                if set(names) & set(channels):
                    names = [f"{var.name}.{c}" for c in aov.channels]
                pixels.append(aov.pixels)
                channels += names
            precision = "float" if any(v.precision == "float" for v in available) else "half"
            write_exr(self.staging.temp_path(name), np.concatenate(pixels, axis=-1), tuple(channels),
                      precision, self.pipeline.spec.output.compression,
                      self.metadata(graph, camera_path))
            written.append({"product": product.path, "file": name, "channels": channels})
        return written


@dataclass
class _Plan:
    """What the stage's RenderSettings and the request decide together (flags win)."""

    width: int
    height: int
    camera: str | None
    purposes: tuple[str, ...]
    conform: str
    pixel_aspect: float
    settings: object = None  # RenderSettingsSpec
    products: list = field(default_factory=list)


def _plan(req: RenderRequest, pipeline: Pipeline, stage, timecode) -> _Plan:
    from usdrender.pipeline import parse_resolution
    from usdrender.scene.camera import CONFORM_POLICIES
    from usdrender.scene.extract import DEFAULT_PURPOSES
    from usdrender.scene.render_settings import read_render_settings

    width, height = pipeline.spec.resolution
    settings = read_render_settings(stage, req.settings, timecode)
    if settings and settings.resolution and req.resolution is None:
        try:
            width, height = parse_resolution(list(settings.resolution))
        except ValueError as exc:
            raise InputError(f"{settings.path}.resolution: {exc}") from None
        check_memory(pipeline, width * pipeline.spec.ssaa, height * pipeline.spec.ssaa)
    conform = req.conform or (settings.conform if settings else "expandAperture")
    if conform not in CONFORM_POLICIES:
        raise InputError(f"{settings.path}.aspectRatioConformPolicy: {conform!r} is not one of "
                         f"{', '.join(CONFORM_POLICIES)}")
    return _Plan(
        width, height,
        camera=req.camera or (settings.camera if settings else None),
        purposes=req.purposes or (settings.purposes if settings and settings.purposes
                                  else DEFAULT_PURPOSES),
        conform=conform,
        pixel_aspect=settings.pixel_aspect if settings else 1.0,
        settings=settings,
        products=settings.products if settings else [],
    )


def render(req: RenderRequest) -> dict:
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
    tonemap = pipeline.pass_named("tonemap")
    colour = ColourManager(pipeline.spec.colour, tone_mapped=bool(tonemap and tonemap.tone_maps))

    from pxr import Usd

    from usdrender.scene import extract_scene, open_stage, resolve_time
    from usdrender.scene.camera import CONFORM_POLICIES
    from usdrender.scene.texture_files import TextureFiles

    if req.conform is not None and req.conform not in CONFORM_POLICIES:
        raise InputError(f"--conform {req.conform}: expected one of {', '.join(CONFORM_POLICIES)}")
    t0 = time.perf_counter()
    stage = open_stage(req.stage, req.load_payloads, variants)
    t_open = time.perf_counter()
    timecodes = [Usd.TimeCode(t) for t in times] if times else [resolve_time(stage, req.time)]
    plan = _plan(req, pipeline, stage, timecodes[0])
    outputs = plan_outputs(outdir, render_outputs(
        plan.products, pipeline.spec.aovs, [1.0 if t.IsDefault() else t.GetValue() for t in timecodes],
        req.frame_padding, bool(times)), req.allow_absolute_products)
    remove_stale_partials(outputs.folders())
    texture_files = TextureFiles()  # shared by all frames: each texture file is read once

    def extract(timecode):
        scene = extract_scene(stage, timecode, camera=plan.camera, force_headlight=req.headlight,
                              stage_path=req.stage, purposes=plan.purposes,
                              texture_files=texture_files)
        _strict_check(req.strict)
        return scene

    scene = extract(timecodes[0])
    t_extract = time.perf_counter()

    # GL only from here on: everything above can fail on bad input without a context.
    from usdrender.gpu.context import create_context, renderer_string
    from usdrender.gpu.scene_buffers import GpuScene, camera_data
    from usdrender.graph import RenderGraph
    from usdrender.passes.base import Frame

    ctx = create_context()
    gpu_scene = graph = None
    try:
        gpu_scene = GpuScene(ctx, scene)
        ctx.finish()
        t_upload = time.perf_counter()
        # with SSAA every pass runs at ssaa x the output resolution; AOVs are resolved on readback
        w, h = plan.width * ssaa, plan.height * ssaa

        def camera(scene):
            return camera_data(scene, w, h, plan.pixel_aspect, plan.conform)

        frame = Frame(ctx, gpu_scene, camera(scene), w, h, {}, colour=colour)
        graph = RenderGraph(pipeline, frame)
        names = list(dict.fromkeys(pipeline.spec.aovs + [
            n for n in ("beauty", "display") if graph.aov_owner(n) is not None]))
        records = []
        with Staging(outdir, outputs.files) as staging:
            writer = _Writer(staging, pipeline, colour, renderer_string(ctx), req.stage, ssaa)
            for i, timecode in enumerate(timecodes):
                signals.progress(i, len(timecodes))
                uploaded = list(GpuScene.NAMES) if i == 0 else []
                extract_ms = (t_extract - t_open) * 1000
                if i > 0:
                    start = time.perf_counter()
                    scene = extract(timecode)
                    extract_ms = (time.perf_counter() - start) * 1000
                    uploaded = gpu_scene.update(scene)
                    frame.camera = camera(scene)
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
                                "camera": _camera_record(scene, frame.camera),
                                "timings_ms": {"extract": extract_ms, "passes": timings},
                                "uploaded": uploaded})
            signals.progress(len(timecodes), len(timecodes))
            manifest = _manifest(req, pipeline, scene, colour, renderer_string(ctx), records,
                                 frame.stats, (t_open - t0) * 1000, (t_upload - t_extract) * 1000,
                                 plan.width, plan.height)
            manifest.update(outputs.manifest())
            if plan.settings:
                manifest["render_settings"] = {"path": plan.settings.path, "conform": plan.conform,
                                               "pixel_aspect": plan.pixel_aspect,
                                               "products": [p.name for p in plan.products]}
            with open(staging.temp_path("render.json"), "w") as fh:
                json.dump(manifest, fh, indent=2)
            staging.commit()
    finally:
        if graph is not None:
            graph.release()
        if gpu_scene is not None:
            gpu_scene.release()
        ctx.release()
        texture_files.close()
    return manifest


def _camera_record(scene, cam) -> dict:
    return {"path": scene.camera.path, "projection": scene.camera.projection,
            "focal_length": scene.camera.focal_length,
            "clipping_range": [scene.camera.near, scene.camera.far],
            "world_to_camera": cam.view.T.tolist()}


def _manifest(req, pipeline, scene, colour, renderer, records, stats, open_ms, upload_ms,
              width, height) -> dict:
    first = records[0]
    manifest = {
        "usdrender": __version__,
        "stage": req.stage,
        "time": first["time"],
        "pipeline": {"source": pipeline.source, "digest": pipeline.digest,
                     "passes": [p.type_name for p in pipeline.passes]},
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
        "stats": stats,
        "files": [f for r in records for f in r["files"]] + [{"file": "render.json"}],
        "warnings": log.take_warnings(),
    }
    if req.frames:
        manifest["frames"] = records
    return manifest
