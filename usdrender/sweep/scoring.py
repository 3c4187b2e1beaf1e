"""A sweep's comparisons with its baseline: the compare engine and thresholds of `usdrender
compare` (by default the FLIP mean of beauty.png), run while the sweep goes on.

FLIP costs about half a second of one core per 960x540 pair and holds the GIL, so it runs in a
worker process: each variant is queued as soon as its folder is complete and the baseline's
is too, and the worker takes them one at a time while the GL thread renders the next variant
(whose passes leave a core idle between them: read-backs, set-up, the writer). What is still
queued when rendering ends is shared between the worker and this process, which also lays out
the contact sheet meanwhile. The answers are the engine's, wherever they are computed."""

from __future__ import annotations

import multiprocessing
import threading
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path


def score(baseline: Path, folder: Path, thresholds, how: str) -> dict:
    """One variant's comparison with the baseline, as sweep.json records it."""
    from usdrender.compare import compare

    if how == "none" and thresholds is None:
        return {"status": "not compared", "exit_code": 0, "flip": None, "results": {}}
    if thresholds is None:  # the FLIP score of the display image, default thresholds
        summary = compare(baseline / "beauty.png", folder / "beauty.png")
    else:
        summary = compare(baseline, folder, thresholds)
    flip = next((r.metrics.flip_mean for r in summary.results
                 if r.name.endswith("beauty.png") and r.metrics), None)
    return {"status": {0: "pass", 1: "warn"}.get(summary.exit_code, "fail"), "exit_code": summary.exit_code,
            "flip": flip, "results": {r.name: r.status for r in summary.results}}


def _warm() -> None:
    """A worker imports what comparing needs before its first variant arrives."""
    import flip_evaluator  # noqa: F401

    import usdrender.compare  # noqa: F401


class Scorer:
    """Scores variants (by folder name, under ``folder``) as they are committed."""

    def __init__(self, folder: Path, baseline: str, thresholds, how: str, worker: bool = True):
        """``worker``: False scores everything in this process, at the end."""
        self.folder, self.baseline, self.thresholds, self.how = folder, baseline, thresholds, how
        self.needed = not (how == "none" and thresholds is None)
        self._lock = threading.Condition()
        self._queue: list[str] = []  # committed variants waiting for the baseline or a scorer
        self._baseline_ready = False
        self._closing = False
        self._results: dict[str, Future] = {}
        self.in_worker = 0  # how many the worker process scored
        self._pool = self._feeder = None
        if self.needed and worker:
            # spawn: a fresh interpreter, none of this process's GL state or threads
            self._pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_warm)
            self._pool.submit(_warm)  # start it now, while this process opens the stage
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

    def _feed(self) -> None:
        """The feeder thread: hands queued variants to the worker process one at a time. If
        the worker cannot start or dies (a signal), what it had is scored in this process."""
        while (name := self._take(wait=True)) is not None:
            try:
                work = self._pool.submit(score, self.folder / self.baseline, self.folder / name,
                                         self.thresholds, self.how)
                outcome = work.result()
            except BrokenProcessPool:
                with self._lock:
                    self._queue.insert(0, name)
                return
            except BaseException as exc:  # re-raised in order by results()
                self._store(name, exception=exc)
                continue
            self._store(name, outcome)
            self.in_worker += 1

    def _store(self, name: str, outcome: dict | None = None, exception: BaseException | None = None) -> None:
        result: Future = Future()
        if exception is not None:
            result.set_exception(exception)
        else:
            result.set_result(outcome)
        with self._lock:
            self._results[name] = result

    def results(self, names: list[str], meanwhile=None) -> tuple[list[dict], object]:
        """Every variant's score, in ``names`` order, once all are committed; ``meanwhile``:
        work for this thread while the worker scores (the contact sheet), then this thread
        scores what is still queued too. Returns (scores, what ``meanwhile`` returned)."""
        done = meanwhile() if meanwhile is not None else None
        if not self.needed:
            return [score(self.folder, self.folder, None, "none") for _ in names], done
        while True:
            while (name := self._take(wait=False)) is not None:
                try:
                    self._store(name, score(self.folder / self.baseline, self.folder / name,
                                            self.thresholds, self.how))
                except Exception as exc:
                    self._store(name, exception=exc)
            self.close()  # waits for the worker's last; one it could not score is queued again
            with self._lock:
                if not self._queue:
                    break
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
