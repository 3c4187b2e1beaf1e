"""`usdrender render`: stage + pipeline -> EXR AOVs, beauty.exr, beauty.png and render.json,
for one time code or a frame range. Orchestration only: a FrameRenderer (one session: one GL
context, one scene upload, one graph) renders; a single frame is committed with its render.json
as one, a frame range frame by frame (usdrender/batch/)."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field

from usdrender import log
from usdrender.output.files import Staging
from usdrender.prepare import prepare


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
    material_purpose: str = "preview"  # UsdShade binding purpose: preview (as Storm), full, all
    complexity: str = "low"  # usdrecord's: low draws subdivision cages; medium..veryhigh refine
    allow_absolute_products: bool = False  # RenderProducts may name files outside outdir
    aov_file: str = "per-aov"  # per-aov: a file per AOV; single: one multi-layer render.exr
    # frame ranges (usdrender/batch)
    resume: bool = False  # skip frames whose manifest and files are complete
    force: bool = False  # resume over a folder rendered with other settings
    fail_fast: bool = False  # stop at the first failed frame
    workers: int = 1  # local worker processes
    scheduler: str | None = None  # Dask scheduler address
    chunk: int = 1  # frames per Dask task
    progress: str = "auto"  # auto, bar, json, alf, none


def render(req: RenderRequest) -> dict:
    log.begin_render()
    prepared = prepare(req)
    if prepared.times is not None:
        from usdrender.batch.run import render_range

        return render_range(req, prepared)
    return _render_one(req, prepared)


def _render_one(req: RenderRequest, prepared) -> dict:
    """One frame: its files and render.json move into place together. The folder's lock is
    held from before the stage opens to the end, as a frame range holds it, so a second render
    into the folder is refused instead of overwriting this one's render.json."""
    from usdrender.batch.lock import FolderLock
    from usdrender.frame_renderer import FrameRenderer

    with FolderLock(prepared.outdir):
        renderer = FrameRenderer(req, prepared)
        try:
            return render_single_frame(renderer, prepared.outdir)
        finally:
            renderer.close()


def render_single_frame(renderer, folder) -> dict:
    """Render ``renderer``'s frame and commit its files with their render.json, as one (the
    caller holds the folder's lock)."""
    frame, manifest = render_frame_manifest(renderer)
    return commit_single_frame(renderer.writer, frame, manifest, folder, lock=False)


def render_frame_manifest(renderer):
    """Render the frame (GL thread) and make its render.json; nothing is written yet."""
    start = time.perf_counter()
    frame = renderer.render(renderer.req.time)
    frame.record["timings_ms"]["frame"] = (time.perf_counter() - start) * 1000
    manifest = {**renderer.summary(frame.record),
                "warnings": log.new_warnings() if renderer.shared_log else log.take_warnings()}
    return frame, manifest


def commit_single_frame(writer, frame, manifest: dict, folder, lock: bool = True) -> dict:
    """Write a rendered frame's files and its render.json, and move them into place together
    (any thread). ``lock``: hold the folder's lock while doing so (a sweep's variant folder,
    below the folder the sweep holds), so that no other render's files interleave with these;
    False where the caller holds it already."""
    if lock:
        from usdrender.batch.lock import FolderLock

        with FolderLock(folder):
            return commit_single_frame(writer, frame, manifest, folder, lock=False)
    with Staging(folder) as staging:
        files = writer.write(frame.files, staging)
        manifest = {**manifest, "files": files + [{"file": "render.json"}]}
        staging.write_bytes("render.json", json.dumps(manifest, indent=2).encode())
        staging.commit()
    return manifest
