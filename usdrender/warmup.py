"""`usdrender warmup`: compile ahead of time every program a render of STAGE through the given
pipelines will use, into the driver's disk cache (`--shader-cache DIR`), so that the first real
render on this or another machine sharing DIR starts warm. It renders one frame of each pipeline
at the resolution given (llvmpipe compiles fragment code again at the first draws, per state of
the textures a program samples: a render's first frame compiles no more), then once more with
the programs read back from the cache, and writes nothing else. ``any_size`` adds small frames
of each power-of-two class of width and height (llvmpipe's state tells a power-of-two texture
from another), so that a render at any resolution finds its programs, at about four times the
compile time."""

from __future__ import annotations

import time

from usdrender import log
from usdrender.gpu.shader_cache import cache_files, use_shader_cache
from usdrender.resources import data_dir

DEFAULT_STAGE = "scenes/default.usda"
# power-of-two and other widths and heights, at full and half resolution alike
SIZES = ((62, 34), (64, 32), (62, 32), (64, 34))


def warmup(stage: str | None, pipelines: list[str], shader_cache: str | None,
           resolution: str | None = None, any_size: bool = False) -> dict:
    from usdrender.pipeline import load_pipeline

    folder = use_shader_cache(shader_cache)
    loaded = [load_pipeline(name, [], resolution) for name in pipelines or ["default"]]
    stage = stage or str(data_dir("scenes").parent / DEFAULT_STAGE)
    start = time.perf_counter()
    programs = _draw_every_frame(stage, loaded, any_size)
    # Drawn again by a new context, which reads the programs back from the disk cache as a
    # render's will: llvmpipe then compiles a few fragment variants that the programs it had
    # just linked did not need (measured: 4 more files for the default pipeline, 2 of them
    # bloom's), and a render after a one-pass warm-up compiled them at its first frame.
    # The second pass compiles only those, a small part of the first's time.
    _draw_every_frame(stage, loaded, any_size)
    seconds = time.perf_counter() - start
    log.take_warnings()
    result = {"stage": stage, "pipelines": [p.source for p in loaded], "programs": programs,
              "any_size": any_size,
              "seconds": seconds, "shader_cache": str(folder) if folder else None,
              "cache_files": cache_files(folder) if folder else None}
    where = f"into {folder} ({result['cache_files']} files)" if folder else \
        "into the driver's default cache (use --shader-cache DIR to choose it)"
    log.info(f"compiled {programs} programs for {len(loaded)} pipeline(s) in {seconds:.1f} s {where}")
    return result


def _draw_every_frame(stage: str, loaded: list, any_size: bool) -> int:
    """One frame of each pipeline (and each size class with ``any_size``) in a new session;
    returns how many programs it linked."""
    from usdrender.session import RenderSession
    from usdrender.timed_frames import TimedFrames

    with RenderSession() as session:
        for pipeline in loaded:
            session.precompile(pipeline)
        timing = TimedFrames(session)
        timing.load(stage)
        for pipeline in loaded:
            for size in (None, *(SIZES if any_size else ())):  # None: the pipeline's own size
                graph = timing.graph(pipeline, size)
                timing.warm(graph)
                for name in graph.aov_specs():
                    graph.read_aov(name)  # some readbacks draw (SSR's upsample)
                timing.release(graph)
        return len(session.programs)
