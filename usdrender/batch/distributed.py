"""Frames on many machines through Dask distributed (`pip install usdrender[distributed]`):
``--scheduler tcp://HOST:PORT`` (or $DASK_SCHEDULER_ADDRESS) submits one task per ``--chunk``
frames. Workers are plain ``dask worker`` processes with usdrender installed; a WorkerPlugin
gives each one GL thread holding one EGL context and one FrameRenderer per request (the stage
opened and the scene uploaded once) across its tasks. Outputs go to the shared -o folder with
the same per-frame commit as a local render. A worker that dies has its task rerun elsewhere by
the scheduler; a frame that raises is tried once more, then reported failed.

A signal to the parent (or --fail-fast) sets the run's Dask Event: tasks not yet running are
cancelled, running ones stop at their next file (removing that frame's partial files) or
before their next frame, and the parent waits for them (STOP_WAIT_S at most) so that what it
reports complete is what is on disk. Dask workers are the cluster's processes: they go on."""

from __future__ import annotations

import hashlib
import pickle
import queue
import threading
import time
import uuid
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from usdrender import log, signals
from usdrender.batch.records import (
    failed_record,
    finish_record,
    render_and_commit_record,
    worker_failed_record,
)
from usdrender.errors import InputError, UsdRenderError

PLUGIN = "usdrender-renderer"
CONNECT_TIMEOUT = "10s"
POLL_S = 0.2  # how often the parent looks for a signal while tasks run
STOP_WAIT_S = 30.0  # how long running tasks may take to stop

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


def _render_chunk(plugin: RendererPlugin, req, frames: list[float],
                  flag: signals.StopFlag) -> list[dict]:
    """On the GL thread: the records of the frames committed, up to a stop (``flag``)."""
    records: list[dict] = []
    with signals.stop_when(flag):
        for t in frames:
            for attempt in (1, 2):
                try:
                    signals.check()
                    records.append(render_and_commit_record(plugin.renderer(req), t))
                    break
                except signals.Interrupted:  # the frame's partial files are removed
                    return records
                except (UsdRenderError, OSError) as exc:
                    if attempt == 2:
                        records.append(worker_failed_record(t, req.frame_padding, exc))
    return records


def on_gl_thread(plugin: RendererPlugin, stop_name: str, fn, *args):
    """In a Dask task: ``fn(*args, flag)`` on the worker's GL thread, its flag set when the
    client sets the Event ``stop_name`` (a thread of the task waits on it)."""
    from distributed import Event, get_client

    stop = Event(stop_name, client=get_client())
    flag = signals.StopFlag()
    if stop.is_set():  # the run stopped before this task started
        flag.set()
    finished = threading.Event()

    def watch() -> None:
        while not finished.is_set():
            if stop.wait(1.0):
                flag.set()
                return

    threading.Thread(target=watch, name="usdrender-stop-watch", daemon=True).start()
    try:
        return plugin.gl.submit(fn, *args, flag).result()
    finally:
        finished.set()


def render_chunk(req, frames: list[float], stop_name: str) -> list[dict]:
    """The Dask task: render and commit ``frames`` on this worker's GL thread."""
    from distributed import get_worker

    plugin = get_worker().plugins[PLUGIN]
    return on_gl_thread(plugin, stop_name, _render_chunk, plugin, req, frames)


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


class Tasks:
    """The futures of a run's tasks, their results read on this thread as they finish, and
    the run's stop: its Event set, the tasks not yet running cancelled, the rest waited for."""

    def __init__(self, client, futures: list) -> None:
        self.client, self.futures = client, futures
        self.pending = set(futures)
        self.finished: queue.Queue = queue.Queue()
        for future in futures:
            future.add_done_callback(self.finished.put)  # called on another thread

    @staticmethod
    def stop_name() -> str:
        return f"usdrender-stop-{uuid.uuid4().hex}"

    def next(self, timeout: float):
        """The next task to finish, or None after ``timeout``."""
        try:
            future = self.finished.get(timeout=timeout)
        except queue.Empty:
            return None
        self.pending.discard(future)
        return future

    def stop(self, stop_name: str) -> list:
        """Stop the run's tasks; the futures that finished meanwhile (the others are cancelled
        after STOP_WAIT_S)."""
        from distributed import Event

        Event(stop_name, client=self.client).set()
        running = {key for keys in self.client.processing().values() for key in keys}
        self.client.cancel([f for f in self.pending if f.key not in running])
        done, deadline = [], time.monotonic() + STOP_WAIT_S
        with signals.deferred():  # a second signal waits for this loop
            while self.pending and time.monotonic() < deadline:
                if (future := self.next(POLL_S)) is not None:
                    done.append(future)
        self.client.cancel(list(self.pending))
        return [f for f in done if f.status == "finished"]


def run_distributed(req, prepared, batch, todo: list[float], progress) -> None:
    from usdrender.batch.local import committed_record, manifest_inodes
    from usdrender.batch.options import scheduler_address

    address = scheduler_address(req.scheduler)
    client = connect(address)
    folder = Path(prepared.outdir)
    before = manifest_inodes(folder)
    try:
        client.register_plugin(RendererPlugin(), name=PLUGIN)
        stop_name = Tasks.stop_name()
        chunks = [todo[i:i + req.chunk] for i in range(0, len(todo), req.chunk)]
        futures = [client.submit(render_chunk, req, chunk, stop_name, pure=False)
                   for chunk in chunks]
        chunk_of = {future.key: chunk for future, chunk in zip(futures, chunks, strict=True)}
        tasks = Tasks(client, futures)

        def finish(future, fail_fast: bool = True) -> None:
            chunk = chunk_of[future.key]
            try:
                records = future.result()
            except Exception as exc:  # noqa: BLE001  (the task's workers kept dying: KilledWorker)
                records = [failed_record(t, req.frame_padding, exc) for t in chunk]
            for record in records:
                finish_record(req, batch, progress, record["frame"], record, fail_fast)

        try:
            while tasks.pending:
                if (future := tasks.next(POLL_S)) is not None:
                    finish(future)
                signals.check()
        except BaseException:  # a signal, --fail-fast: the tasks stop first
            for future in tasks.stop(stop_name):
                finish(future, fail_fast=False)
            for t in todo:  # frames whose task was cut off after committing them
                if t not in batch.records and (record := committed_record(
                        folder, t, req.frame_padding, before)) is not None:
                    finish_record(req, batch, progress, t, record, fail_fast=False)
            if (signum := signals.stopping()) is not None:  # batch/run.py counts the frames
                raise signals.interrupted(signum) from None
            raise
    finally:
        client.close()
