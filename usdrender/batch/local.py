"""--workers N: local worker processes, each with its own EGL context and its own FrameRenderer
(stage opened and scene uploaded once per process), taking frames from one queue as they
become free. Each worker commits the frames it renders; the parent keeps the summary. A worker
that dies has its frame tried once more by a fresh pool; a frame that fails twice is failed."""

from __future__ import annotations

import multiprocessing
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from usdrender import log
from usdrender.batch.records import (
    failed_record,
    finish_record,
    render_and_commit_record,
    worker_failed_record,
)
from usdrender.errors import UsdRenderError

_renderer = None  # the worker process's FrameRenderer


def _start(req) -> None:
    from usdrender.memory import tune_for_batch

    global _renderer
    tune_for_batch()
    log.begin_render()
    _renderer = None
    try:
        from usdrender.frame_renderer import FrameRenderer

        _renderer = FrameRenderer(req)
    except UsdRenderError as exc:  # reported with the first frame this worker takes
        _renderer = exc


def render_and_commit(t: float) -> dict:
    """In a worker: render frame ``t`` and commit it; the frame's record (or its failure)."""
    renderer = _renderer
    if isinstance(renderer, BaseException):
        raise renderer
    try:
        return render_and_commit_record(renderer, t)
    except (UsdRenderError, OSError) as exc:
        return worker_failed_record(t, renderer.req.frame_padding, exc)


def run_local(req, prepared, batch, todo: list[float], progress) -> None:
    """Keep one frame in flight per worker, so a dead worker costs only the frames then
    rendering (each such frame is tried again by a fresh pool, twice at most)."""
    context = multiprocessing.get_context("spawn")  # a fresh process: no inherited GL state
    attempts = {t: 0 for t in todo}
    queued = list(todo)
    while queued:
        with ProcessPoolExecutor(max_workers=req.workers, mp_context=context,
                                 initializer=_start, initargs=(req,)) as pool:
            futures: dict = {}
            try:
                while queued or futures:
                    while queued and len(futures) < req.workers:
                        t = queued.pop(0)
                        attempts[t] += 1
                        futures[pool.submit(render_and_commit, t)] = t
                    done, _ = wait(futures, return_when=FIRST_COMPLETED)
                    for future in done:
                        t = futures.pop(future)
                        finish_record(req, batch, progress, t, future.result())
            except BrokenProcessPool:
                # a worker died (killed, out of memory): its frames go to a fresh pool
                for t in futures.values():
                    if attempts[t] >= 2:
                        record = failed_record(t, req.frame_padding,
                                               RuntimeError("its worker process died twice"))
                        finish_record(req, batch, progress, t, record)
                    else:
                        queued.insert(0, t)
