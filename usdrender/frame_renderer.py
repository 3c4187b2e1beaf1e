"""One process's renderer for a request, used by a single render, a frame range (batch/) and a
sweep's variants alike: the stage opened once, the scene uploaded once (later frames upload
only what changed), the graph built once; then one frame at a time, read back into
PendingFiles on the GL thread, to be committed on its own (batch/commit.py, any thread)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from usdrender import __version__
from usdrender.frames import frame_suffix
from usdrender.output.files import remove_stale_partials
from usdrender.output.layers import SINGLE_FILE
from usdrender.output.paths import OutputPlan, plan_outputs, render_outputs
from usdrender.output.writer import AovWriter, PendingFile
from usdrender.plan import make_plan, requested_aovs, strict_check
from usdrender.prepare import PreparedRequest, prepare


@dataclass
class RenderedFrame:
    number: float  # the frame number in file names ($F); 1 for a single render at the default time
    files: list[PendingFile]
    record: dict  # time, camera, timings, uploaded buffers
    warnings: list[str] = field(default_factory=list)


def camera_record(scene, cam) -> dict:
    return {"path": scene.camera.path, "projection": scene.camera.projection,
            "focal_length": scene.camera.focal_length,
            "clipping_range": [scene.camera.near, scene.camera.far],
            "world_to_camera": cam.view.T.tolist()}


class FrameRenderer:
    """``session``: a session to share (a sweep's variants): its stage is reused when it is the
    request's, with the request's variant selections applied, and it is not closed here."""

    def __init__(self, req, prepared: PreparedRequest | None = None, session=None):
        from usdrender.scene.render_settings import bind_vars
        from usdrender.session import RenderSession
        from usdrender.timed_frames import TimedFrames

        self.req = req
        self.prepared = prepared or prepare(req)
        self.digests: dict | None = None  # what a range's manifests record it rendered from
        self.pipeline = self.prepared.pipeline
        self.owns_session = session is None
        self.shared_log = session is not None  # a sweep's variants: warnings per variant
        self.session = session or RenderSession()
        # the graph, its colour transform, camera and timed runs as every benchmark makes them
        self.frames = TimedFrames(self.session)
        self.colour = self.frames.colour(self.pipeline)
        # textures decode into this render's working space
        self.session.texture_files.use_colour(self.colour.texture_colour())
        try:
            self.session.precompile(self.pipeline)
            start = time.perf_counter()
            if self.session.stage is not None and self.session.stage_key == (req.stage, req.load_payloads):
                self.stage = self.session.select_variants(self.prepared.variants)
            else:
                self.stage = self.session.open_stage(req.stage, req.load_payloads, self.prepared.variants)
            self.open_ms = (time.perf_counter() - start) * 1000
            self.plan = make_plan(req, self.pipeline, self.stage, self.timecode(self.first_time))
            bind_vars(self.plan.products, self.pipeline.validated_wiring.offered())
            self.outputs = self.check_outputs()
        except BaseException:
            if self.owns_session:
                self.session.close()
            raise
        self.graph = None
        self.writer: AovWriter | None = None
        self.scene = None
        self.upload_ms = 0.0
        self.first_pass_at: float | None = None  # wall time of the first pass (start-up)
        # a camera-less stage over a frame range: the bounds it is framed by (union over the
        # range), found with the first frame rendered here, whichever it is
        self.framing = None
        self._framing_checked = not self.numbered
        self._warned_opaque = False  # transparent prims a pipeline draws opaque: said once
        self._needs_motion: bool | None = None

    def check_outputs(self) -> OutputPlan:
        """Every file of every frame, resolved against the output folder and checked (inside
        it, no collisions) before anything renders; then partial files of killed runs in
        those folders are removed (usdrender/output/paths.py, files.py)."""
        offered = self.pipeline.validated_wiring.offered(self.pipeline.spec.aovs)
        names = [n for n in dict.fromkeys([*self.pipeline.spec.aovs, "beauty", "display"]) if n in offered]
        times = self.prepared.times or [self.first_time]
        numbers = [1.0 if self.timecode(t).IsDefault() else self.timecode(t).GetValue() for t in times]
        files = {n: offered[n].filename for n in names}
        if self.single_file:
            files = {n: f for n, f in files.items() if offered[n].kind == "display"}
            files["the multi-layer file"] = SINGLE_FILE
        outputs = plan_outputs(self.prepared.outdir, render_outputs(
            self.plan.products, files, numbers,
            self.req.frame_padding, self.numbered), getattr(self.req, "allow_absolute_products", False))
        remove_stale_partials(outputs.folders())
        return outputs

    @property
    def single_file(self) -> bool:
        """--aov-file single, for a render without RenderProducts (which decide the files)."""
        return getattr(self.req, "aov_file", "per-aov") == "single" and not self.plan.products

    @property
    def first_time(self) -> float | None:
        times = self.prepared.times
        return times[0] if times else self.req.time

    @property
    def numbered(self) -> bool:
        return self.prepared.times is not None

    def timecode(self, t: float | None):
        from pxr import Usd

        from usdrender.scene import resolve_time

        return Usd.TimeCode(t) if self.numbered else resolve_time(self.stage, t)

    @property
    def size(self) -> tuple[int, int]:
        ssaa = self.pipeline.spec.ssaa
        return self.plan.width * ssaa, self.plan.height * ssaa

    def names(self) -> list[str]:
        return list(dict.fromkeys(self.pipeline.spec.aovs + [
            n for n in ("beauty", "display") if self.graph.aov_owner(n) is not None]))

    def render(self, t: float | None) -> RenderedFrame:
        """Render the frame at time ``t`` and read its AOVs back (GL thread)."""
        timecode = self.timecode(t)
        start = time.perf_counter()
        # what the scene depends on: a sweep's variants that change none of it reuse the scene
        key = (timecode.GetValue() if not timecode.IsDefault() else None, self.plan.camera,
               self.req.headlight, self.plan.purposes, tuple(self.prepared.variants),
               self.req.material_purpose, self.req.complexity,
               self.session.texture_files.colour.key, self.req.frames, self.needs_motion)
        if self.session.scene is not None and self.session.scene_key == key:
            scene, uploaded = self.session.scene, []
            extract_ms = 0.0
        else:
            hits = self.session.mesh_cache.hits
            scene = self.extract(timecode)
            strict_check(self.req.strict)
            extract_ms = (time.perf_counter() - start) * 1000
            uploaded = None
            scene.metadata["static_meshes_reused"] = self.session.mesh_cache.hits - hits
        start = time.perf_counter()
        if uploaded is None:
            uploaded = self.session.upload(scene)
            self.session.scene_key = key
        if self.graph is not None and self.session.features(self.pipeline) != self.graph.features:
            # the scene asks for other shader variants now (a light starts casting, a material
            # needs the extended G-buffer): a graph made for it
            self.session.release_graph(self.graph)
            self.graph = None
        if self.graph is None:
            if self.writer is None:  # the first frame: its upload is the render's start-up
                self.session.ctx.finish()
                self.upload_ms = (time.perf_counter() - start) * 1000
                self.writer = AovWriter(self.pipeline, self.colour, self.session.renderer,
                                        self.req.stage, self.pipeline.spec.ssaa)
            self.graph = self.frames.graph(self.pipeline, self.size, aovs=self.requested, scene=scene)
        self.scene = scene
        graph = self.graph
        graph.camera = self.frames.camera(self.size, self.plan.pixel_aspect, self.plan.conform, scene)
        if not self._warned_opaque:
            self._warned_opaque = True
            self.warn_transparent_drawn_opaque(scene)
        if self.first_pass_at is None:
            self.first_pass_at = time.time()
        timings = self.frames.timed(graph, 1)[0]
        # NaNs the HDR clamp replaced (a reusing graph counted them per pass itself)
        nonfinite = self.session.gpu_scene.nonfinite.take() + graph.counted_nonfinite
        graph.stats["nonfinite_pixels"] = graph.stats.get("nonfinite_pixels", 0) + nonfinite
        # $F of a single render is its time code, or frame 1 at the default time
        number = 1.0 if timecode.IsDefault() else timecode.GetValue()
        if self.plan.products:
            files = self.writer.collect_products(graph, self.plan.products, scene.camera.path, number,
                                                 self.req.frame_padding, self.numbered)
        else:
            suffix = f".{frame_suffix(number, self.req.frame_padding)}" if self.numbered else ""
            collect = self.writer.collect_single if self.single_file else self.writer.collect
            files = collect(graph, self.names(), scene.camera.path, suffix)
        record = {"time": scene.metadata["time"], "camera": camera_record(scene, graph.camera),
                  "timings_ms": {"extract": extract_ms, "passes": timings}, "uploaded": uploaded,
                  "nonfinite_pixels": nonfinite,
                  "static_meshes_reused": scene.metadata.get("static_meshes_reused", 0)}
        if getattr(graph, "reused", None):  # passes whose results stood from the last render
            record["reused_passes"] = list(graph.reused)
        return RenderedFrame(number, files, record)

    def warn_transparent_drawn_opaque(self, scene) -> None:
        """A pipeline without a transparent pass draws transparent materials opaque (the
        scene's features say so): say how many prims that concerns and the first."""
        from usdrender.scene.transparency import transparent_prims

        if self.pipeline.draws_transparent:
            return
        prims = transparent_prims(scene)
        if prims:
            from usdrender import log

            log.warn(f"{len(prims)} prim(s) with transparent materials drawn opaque: the pipeline "
                     f"has no transparent pass (first: {prims[0]})")

    def extract(self, timecode):
        """The scene at ``timecode``; a camera-less stage over a frame range is framed by the
        union of its bounds over the whole range (workers render frames out of order, so the
        framing comes from the range, not from the frames seen so far)."""
        from usdrender.scene.camera import sequence_framing

        def at(tc, framing=None, velocity_base=None):
            # one frame alone reads every mesh once: asking USD which are static would not pay,
            # unless the scene is read again at the shutter's times
            keep = self.numbered or not self.owns_session or self.needs_motion
            return self.session.extract(tc, keep_static=keep, camera=self.plan.camera,
                                        force_headlight=self.req.headlight,
                                        purposes=self.plan.purposes,
                                        material_purpose=self.req.material_purpose,
                                        complexity=self.req.complexity,
                                        framing_bounds=framing,
                                        velocity_base=velocity_base)

        scene = at(timecode, self.framing)
        if not self._framing_checked:
            self._framing_checked = True
            self.framing = sequence_framing(scene, [self.timecode(t) for t in self.prepared.times],
                                            at)
            if self.framing is not None:
                scene = at(timecode, self.framing)
        if self.needs_motion:
            scene.motion = self.motion(scene, timecode, at)
        return scene

    @property
    def requested(self) -> list[str]:
        """The AOVs the graph keeps passes for: the pipeline's, beauty and display, and those
        the RenderProducts' vars answer to (a husk-style stage asks through its RenderVars)."""
        return requested_aovs(self.pipeline, self.plan.products)

    @property
    def needs_motion(self) -> bool:
        """Whether a pass that reads the scene at the shutter's times is live for this render's
        AOVs (the motion pass, culled unless motion is asked for)."""
        if self._needs_motion is None:
            self._needs_motion = any(type(node.instance).needs_motion
                                     for node in self.pipeline.wire(requested=self.requested).live())
        return self._needs_motion

    def motion(self, scene, timecode, at):
        """``scene``'s motion over the shutter: the scene extracted at the shutter's open (unless
        that is the frame) and close, its PointInstancers moved from the frame's samples by
        their velocities, a camera-less stage framed as the frame is (scene/motion.py)."""
        from pxr import Usd

        from usdrender import log
        from usdrender.scene.motion import blur_scales, match_motion, shutter_interval
        from usdrender.scene.types import SceneMotion

        if timecode.IsDefault():
            log.warn("motion AOV at the default time code (the stage has no time range): no "
                     "times around it, so its motion is 0; render at a --time or --frames")
            return SceneMotion.still(scene)
        settings = self.plan.settings
        shutter = shutter_interval(scene.camera, settings.shutter if settings else None,
                                   settings.path if settings else "")
        t = timecode.GetValue()
        framing = self.framing if self.framing is not None else scene.bounds

        # a camera-less stage is framed by the frame's bounds at every time: its camera stays
        def shifted(offset: float):
            return at(Usd.TimeCode(t + offset), framing, timecode) if offset != 0.0 else None

        at_open, at_close = shifted(shutter[0]), shifted(shutter[1])
        return match_motion(scene, at_open, at_close, shutter,
                            blur_scales(self.stage, scene, timecode))

    def summary(self, first: dict | None = None) -> dict:
        """What render.json says about the whole render: the first frame's scene and graph,
        and with ``first`` (a frame's record) its time, camera and timings."""
        scene, pipeline, plan = self.scene, self.pipeline, self.plan
        stats = dict(self.graph.stats) if self.graph else {}
        ids = stats.pop("ids", None)  # the ids pass's tables: their own key (docs/outputs.md)
        out = {
            "usdrender": __version__,
            "stage": self.req.stage,
            "pipeline": {"source": pipeline.source, "digest": pipeline.digest,
                         "passes": [p.name for p in pipeline.passes],
                         "culled": [n.name for n in self.graph.wiring.nodes if n.culled]
                         if self.graph else []},
            "resolution": [plan.width, plan.height],
            "ssaa": pipeline.spec.ssaa,
            "colour": self.colour.describe(),
            "gl_renderer": self.session.renderer,
            "stats": stats,
            "started_first_pass_at": self.first_pass_at,
        }
        if scene is not None:
            out["scene"] = {"meshes": len(scene.meshes), "triangles": scene.triangle_count,
                            "materials": sum(not m.is_fallback for m in scene.materials),
                            "lights": len(scene.lights), "up_axis": scene.metadata["up_axis"],
                            "meters_per_unit": scene.metadata["meters_per_unit"],
                            "purposes": scene.metadata["purposes"],
                            "material_purpose": self.req.material_purpose,
                            "complexity": self.req.complexity}
        if ids is not None:
            out["ids"] = ids
        out.update(self.outputs.manifest())  # absolute_products, when allowed and used
        if plan.settings:
            out["render_settings"] = {"path": plan.settings.path, "conform": plan.conform,
                                      "pixel_aspect": plan.pixel_aspect,
                                      "products": [p.name for p in plan.products]}
        if first is not None:
            timings = first["timings_ms"]
            out.update({"time": first["time"], "camera": first["camera"],
                        "timings_ms": {"stage_open": self.open_ms, "extract": timings["extract"],
                                       "upload": self.upload_ms, "passes": timings["passes"],
                                       **({"frame": timings["frame"]} if "frame" in timings else {})}})
            if first.get("reused_passes"):
                out["reused_passes"] = first["reused_passes"]
        return out

    def close(self) -> None:
        if self.owns_session:
            self.session.close()
        elif self.graph is not None:
            self.session.release_graph(self.graph)
            self.graph = None
