"""A sweep's comparisons with its baseline: the compare engine and thresholds of `usdrender
compare` (by default the FLIP mean of beauty.png), run while the sweep goes on.

FLIP costs about 0.7 s of CPU per 960x540 pair and holds the GIL, so it runs in worker
processes: each variant is queued as soon as its folder and the baseline's are complete, and
one worker takes them one at a time while the GL thread renders the next variants. A worker
runs FLIP on one OpenMP thread: FLIP's answer does not depend on its thread count (checked
bit for bit), and one thread leaves the other core to the passes, where two would spin-wait
between FLIP's parallel loops (a third more CPU per pair on this machine's two cores). What
is still queued when rendering ends goes to both workers at once, while this process lays out
the contact sheet. Should the workers fail to start or die (a signal), this process scores
what they left. The answers are the engine's wherever they are computed."""

from __future__ import annotations

import multiprocessing
import os
import threading
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

WORKERS = 2  # one while rendering, both for what is left at the end


def score(baseline: Path, folder: Path, thresholds, how: str) -> dict:
    """One variant's comparison with the baseline, as sweep.json records it. Without
    thresholds a variant is scored, not judged: beauty.png's FLIP against the baseline's and
    "same" or "differs" (exit code 0; only an image that cannot be compared is an error, with
    compare's code); with thresholds its verdict and exit code are compare's."""
    from usdrender.compare import compare

    if how == "none" and thresholds is None:
        return {"status": "not compared", "exit_code": 0, "flip": None, "results": {}}
    if thresholds is None:  # the FLIP score of the display image
        summary = compare(baseline / "beauty.png", folder / "beauty.png", always_flip=True)
    else:  # beauty.png's FLIP is the variant's score, whatever decides its verdict
        summary = compare(baseline, folder, thresholds, always_flip=("beauty.png",))
    flip = next((r.metrics.flip_mean for r in summary.results
                 if r.name.endswith("beauty.png") and r.metrics), None)
    results = {r.name: r.status for r in summary.results}
    if thresholds is not None:
        status, code = {0: "pass", 1: "warn"}.get(summary.exit_code, "fail"), summary.exit_code
    else:
        (result,) = summary.results
        if result.metrics is None:  # unreadable, missing, mismatched: not a score
            status, code = result.status, summary.exit_code
        else:
            status, code = ("same" if result.metrics.max_abs == 0 else "differs"), 0
    return {"status": status, "exit_code": code, "flip": flip, "results": results}


def _warm() -> None:
    """A worker's start: one OpenMP thread for FLIP (read when its library loads, so before
    the import), and what comparing needs imported before the first variant arrives."""
    os.environ["OMP_NUM_THREADS"] = "1"
    import flip_evaluator  # noqa: F401

    import usdrender.compare  # noqa: F401


class Scorer:
    """Scores variants (by folder name, under ``folder``) as they are committed."""

    def __init__(self, folder: Path, baseline: str, thresholds, how: str, worker: bool = True):
        """``worker``: False scores everything in this process, at the end."""
        self.folder, self.baseline, self.thresholds, self.how = folder, baseline, thresholds, how
        self.needed = not (how == "none" and thresholds is None)
        self._lock = threading.Condition()
        self._queue: list[str] = []  # committed variants waiting for the baseline or a worker
        self._baseline_ready = False
        self._closing = False
        self._results: dict[str, Future] = {}
        self.in_worker = 0  # how many the worker processes scored
        self._pool = self._feeder = None
        if self.needed and worker:
            # spawn: fresh interpreters, none of this process's GL state or threads; both start
            # now, while this process opens the stage
            self._pool = ProcessPoolExecutor(WORKERS, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_warm)
            for _ in range(WORKERS):
                self._pool.submit(_warm)
            self._feeder = threading.Thread(target=self._feed, name="usdrender-scores", daemon=True)
            self._feeder.start()

    def committed(self, name: str) -> None:
        """Variant ``name``'s files are in place (any thread)."""
        with self._lock:
            self._queue.append(name)
            self._baseline_ready |= name == self.baseline
            self._lock.notify_all()

    def _take(self, wait: bool) -> str | None:
        with self._lock:
            while wait and not self._closing and not (self._baseline_ready and self._queue):
                self._lock.wait()
            if self._baseline_ready and self._queue and not (wait and self._closing):
                return self._queue.pop(0)
            return None

    def _submit(self, name: str) -> Future | None:
        """``name`` to a worker; None (and ``name`` queued again) when the workers are gone."""
        try:
            return self._pool.submit(score, self.folder / self.baseline, self.folder / name,
                                     self.thresholds, self.how)
        except (BrokenProcessPool, RuntimeError):
            self._requeue(name)
            return None

    def _requeue(self, name: str) -> None:
        with self._lock:
            self._queue.insert(0, name)

    def _collect(self, name: str, work: Future) -> bool:
        """A worker's answer for ``name`` stored; False when the worker died (``name`` queued
        again for this process)."""
        try:
            self._store(name, work.result())
        except BrokenProcessPool:
            self._requeue(name)
            return False
        except BaseException as exc:  # re-raised in order by results()
            self._store(name, exception=exc)
            return True
        self.in_worker += 1
        return True

    def _feed(self) -> None:
        """While the sweep renders: queued variants to one worker, one at a time."""
        while (name := self._take(wait=True)) is not None:
            work = self._submit(name)
            if work is None or not self._collect(name, work):
                return

    def _store(self, name: str, outcome: dict | None = None,
               exception: BaseException | None = None) -> None:
        result: Future = Future()
        if exception is not None:
            result.set_exception(exception)
        else:
            result.set_result(outcome)
        with self._lock:
            self._results[name] = result

    def results(self, names: list[str], meanwhile=None) -> tuple[list[dict], object]:
        """Every variant's score, in ``names`` order, once all are committed; ``meanwhile``:
        work for this thread while the workers score (the contact sheet). Returns (scores,
        what ``meanwhile`` returned)."""
        if not self.needed:
            return [score(self.folder, self.folder, None, "none") for _ in names], \
                meanwhile() if meanwhile is not None else None
        pending = {}
        if self._pool is not None:  # what is left, to both workers at once
            while (name := self._take(wait=False)) is not None and (work := self._submit(name)):
                pending[name] = work
        done = meanwhile() if meanwhile is not None else None
        for name, work in pending.items():
            self._collect(name, work)
        self.close()  # the feeder's last variant scored (or queued again)
        while (name := self._take(wait=False)) is not None:  # what no worker could score
            try:
                self._store(name, score(self.folder / self.baseline, self.folder / name,
                                        self.thresholds, self.how))
            except Exception as exc:
                self._store(name, exception=exc)
        return [self._results[n].result() for n in names], done

    def close(self) -> None:
        with self._lock:
            self._closing = True
            self._lock.notify_all()
        if self._feeder is not None:
            self._feeder.join()
            self._feeder = None
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None
