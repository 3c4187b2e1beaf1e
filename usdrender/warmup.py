"""`usdrender warmup`: compile ahead of time every program a render of STAGE through the given
pipelines will use, into the driver's disk cache (`--shader-cache DIR`), so that the first real
render on this or another machine sharing DIR starts warm. It renders one frame of each pipeline
at the size a render would (--res, else the stage's RenderSettings, else the pipeline's) and
reads back what a render would write (the pipeline's AOVs and those the stage's RenderProducts
ask for; ``all_aovs``: every AOV the pipeline offers), since llvmpipe compiles fragment code
again at the first draws, per state of the textures a program samples. Then it draws once more
with the programs read back from the cache, and writes nothing else. ``any_size`` adds small frames
of each power-of-two class of width and height (llvmpipe's state tells a power-of-two texture
from another), so that a render at any resolution finds its programs, at about four times the
compile time."""

from __future__ import annotations

import copy
import time

from usdrender import log
from usdrender.gpu.shader_cache import cache_files, use_shader_cache
from usdrender.resources import data_dir

DEFAULT_STAGE = "scenes/default.usda"
# power-of-two and other widths and heights, at full and half resolution alike
SIZES = ((62, 34), (64, 32), (62, 32), (64, 34))


def warmup(stage: str | None, pipelines: list[str], shader_cache: str | None,
           resolution: str | None = None, any_size: bool = False, all_aovs: bool = False) -> dict:
    from usdrender.pipeline import load_pipeline

    folder = use_shader_cache(shader_cache)
    loaded = [load_pipeline(name, [], resolution) for name in pipelines or ["default"]]
    stage = stage or str(data_dir("scenes").parent / DEFAULT_STAGE)
    start = time.perf_counter()
    opened, programs = _draw_every_frame(stage, None, loaded, any_size, all_aovs, resolution)
    # Drawn again by a new context, which reads the programs back from the disk cache as a
    # render's will: llvmpipe then compiles a few fragment variants that the programs it had
    # just linked did not need (measured: 4 more files for the default pipeline, 2 of them
    # bloom's), and a render after a one-pass warm-up compiled them at its first frame.
    # The second pass reuses the first's scene and compiles only those.
    _draw_every_frame(stage, opened, loaded, any_size, all_aovs, resolution)
    seconds = time.perf_counter() - start
    log.take_warnings()
    result = {"stage": stage, "pipelines": [p.source for p in loaded], "programs": programs,
              "any_size": any_size, "all_aovs": all_aovs,
              "seconds": seconds, "shader_cache": str(folder) if folder else None,
              "cache_files": cache_files(folder) if folder else None}
    where = f"into {folder} ({result['cache_files']} files)" if folder else \
        "into the driver's default cache (use --shader-cache DIR to choose it)"
    log.info(f"compiled {programs} programs for {len(loaded)} pipeline(s) in {seconds:.1f} s {where}")
    return result


def _draw_every_frame(stage: str, opened: tuple | None, loaded: list, any_size: bool,
                      all_aovs: bool, resolution: str | None) -> tuple[tuple, int]:
    """One frame of each pipeline (and each size class with ``any_size``) in a new session;
    ``opened``: the (scene, RenderSettings) a first pass extracted, None to open STAGE here.
    Returns them and how many programs the session linked."""
    from usdrender.session import RenderSession
    from usdrender.timed_frames import TimedFrames

    with RenderSession() as session:
        for pipeline in loaded:
            session.precompile(pipeline)
        timing = TimedFrames(session)
        if opened is None:
            scene = timing.open(stage)
            opened = scene, _render_settings(session.stage)
        scene, settings = opened
        timing.upload(scene)
        for pipeline in loaded:
            aovs = None if all_aovs else _rendered_aovs(pipeline, settings)
            for size in (_render_size(pipeline, settings, resolution), *(SIZES if any_size else ())):
                graph = timing.graph(pipeline, size, aovs=aovs)
                timing.warm(graph)
                for name in graph.aov_specs() if aovs is None else aovs:
                    if graph.aov_owner(name) is not None:
                        graph.read_aov(name)  # some readbacks draw (SSR's upsample)
                timing.release(graph)
        return opened, len(session.programs)


def _render_settings(stage):
    """The stage's own RenderSettings (its renderSettingsPrimPath), as a render reads them."""
    from pxr import Usd

    from usdrender.scene.render_settings import read_render_settings

    return read_render_settings(stage, None, Usd.TimeCode.Default())


def _render_size(pipeline, settings, resolution: str | None) -> tuple[int, int]:
    """The size a render draws at: --res, else the RenderSettings' resolution, else the
    pipeline's; times its supersampling."""
    from usdrender.plan import settings_resolution

    width, height = settings_resolution(pipeline, settings, resolution is not None)
    return width * pipeline.spec.ssaa, height * pipeline.spec.ssaa


def _rendered_aovs(pipeline, settings) -> list[str]:
    """What a render of the stage writes (plan.requested_aovs), each pipeline binding the
    RenderProducts' vars for itself."""
    from usdrender.plan import requested_aovs
    from usdrender.scene.render_settings import bind_vars

    products = copy.deepcopy(settings.products) if settings is not None else []
    bind_vars(products, pipeline.validated_wiring.offered())
    return requested_aovs(pipeline, products)
