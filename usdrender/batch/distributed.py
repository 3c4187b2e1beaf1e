"""Frames on many machines through Dask distributed (`pip install usdrender[distributed]`):
``--scheduler tcp://HOST:PORT`` (or $DASK_SCHEDULER_ADDRESS) submits one task per ``--chunk``
frames. Workers are plain ``dask worker`` processes with usdrender installed; a WorkerPlugin
gives each one GL thread holding one EGL context and one FrameRenderer per request (the stage
opened and the scene uploaded once) across its tasks. Outputs go to the shared -o folder with
the same per-frame commit as a local render. A worker that dies has its task rerun elsewhere by
the scheduler; a frame that raises is tried once more, then reported failed."""

from __future__ import annotations

import hashlib
import pickle
from concurrent.futures import ThreadPoolExecutor

from usdrender import log
from usdrender.batch.records import (
    failed_record,
    finish_record,
    render_and_commit_record,
    worker_failed_record,
)
from usdrender.errors import InputError, UsdRenderError

PLUGIN = "usdrender-renderer"
CONNECT_TIMEOUT = "10s"

try:  # the plugin's base class, when distributed is installed (workers always have it)
    from distributed.diagnostics.plugin import WorkerPlugin
except ImportError:  # pragma: no cover - checked by run_distributed before use
    WorkerPlugin = object


def _key(req) -> str:
    return hashlib.sha256(pickle.dumps(req)).hexdigest()[:16]


class RendererPlugin(WorkerPlugin):
    """Per worker process: one GL thread and the FrameRenderers made on it."""

    name = PLUGIN

    def setup(self, worker=None) -> None:
        from usdrender.memory import tune_for_batch

        tune_for_batch()
        self.gl = ThreadPoolExecutor(1, thread_name_prefix="usdrender-gl")
        self.renderers: dict = {}
        self._sweep = None  # a sweep's RenderSession (usdrender/sweep/parallel.py)
        log.begin_render()

    def teardown(self, worker=None) -> None:
        def close() -> None:
            for renderer in self.renderers.values():
                if not isinstance(renderer, BaseException):
                    renderer.close()
            self.renderers.clear()
            if self._sweep is not None:
                self._sweep.close()
                self._sweep = None

        self.gl.submit(close).result()
        self.gl.shutdown()

    def sweep_session(self):
        """This worker's session for sweep variants, made on first use (GL thread)."""
        if self._sweep is None:
            from usdrender.session import RenderSession

            self._sweep = RenderSession()
        return self._sweep

    def renderer(self, req):
        """This worker's renderer for ``req``; called on the GL thread."""
        from usdrender.frame_renderer import FrameRenderer

        key = _key(req)
        if key not in self.renderers:
            try:
                self.renderers[key] = FrameRenderer(req)
            except UsdRenderError as exc:
                self.renderers[key] = exc
        found = self.renderers[key]
        if isinstance(found, BaseException):
            raise found
        return found


def _render_chunk(plugin: RendererPlugin, req, frames: list[float]) -> list[dict]:
    records = []
    for t in frames:
        for attempt in (1, 2):
            try:
                records.append(render_and_commit_record(plugin.renderer(req), t))
                break
            except (UsdRenderError, OSError) as exc:
                if attempt == 2:
                    records.append(worker_failed_record(t, req.frame_padding, exc))
    return records


def render_chunk(req, frames: list[float]) -> list[dict]:
    """The Dask task: render and commit ``frames`` on this worker's GL thread."""
    from distributed import get_worker

    plugin = get_worker().plugins[PLUGIN]
    return plugin.gl.submit(_render_chunk, plugin, req, frames).result()


def connect(address: str):
    try:
        from distributed import Client
    except ImportError:
        raise InputError("--scheduler needs Dask distributed: pip install 'usdrender[distributed]'") \
            from None
    try:
        return Client(address, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError) as exc:
        raise InputError(f"--scheduler {address}: cannot reach the scheduler ({exc})") from None


def run_distributed(req, prepared, batch, todo: list[float], progress) -> None:
    from distributed import as_completed

    from usdrender.batch.options import scheduler_address

    address = scheduler_address(req.scheduler)
    client = connect(address)
    try:
        client.register_plugin(RendererPlugin(), name=PLUGIN)
        chunks = [todo[i:i + req.chunk] for i in range(0, len(todo), req.chunk)]
        futures = {client.submit(render_chunk, req, chunk, pure=False): chunk for chunk in chunks}
        for future in as_completed(futures):
            chunk = futures[future]
            try:
                records = future.result()
            except Exception as exc:  # noqa: BLE001  (the task's workers kept dying: KilledWorker)
                records = [failed_record(t, req.frame_padding, exc) for t in chunk]
            for record in records:
                finish_record(req, batch, progress, record["frame"], record)
    finally:
        client.close()
