"""SIGTERM, SIGHUP and SIGINT during a render: stop after the current write, leave no partial
file, say what was complete, exit 128 + the signal number.

The handler only records the signal; the render calls check() between writes (Staging does it
before each file), so an image is never cut off half-way. A second signal stops at once (the
staging context still removes the partial files), except while files are being moved into
place (deferred()), which is short and must not be torn. Handlers are installed by the command
line around a render (stop_on_signals); check() is a no-op without them, so library callers
keep Python's own behaviour.

Worker processes (usdrender/batch/local.py) keep handlers of their own for their whole life
(serve_as_worker): a worker has nothing to clean up but the files of the frame it is writing,
so a signal ends it at once unless it is inside writing(), and right after that block
otherwise. A thread that is told to stop by something other than a signal (a Dask task, whose
client set its stop event) registers a StopFlag (stop_when), which check() reads too.

The program itself (usdrender/cli.py's main) installs handlers before its heavy imports
(install): while it starts nothing is written, so a signal then ends it at once with one line.
Once its command runs (started), a signal outside a render raises Stopped where the program is,
as Ctrl-C raises KeyboardInterrupt, so that what it holds is released on the way out."""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

from usdrender.errors import UsdRenderError

SIGNALS = tuple(s for s in (getattr(signal, n, None) for n in ("SIGTERM", "SIGHUP", "SIGINT"))
                if s is not None)


class Interrupted(UsdRenderError):
    """The render was stopped by a signal; exit code 128 + its number (SIGINT: 130)."""

    def __init__(self, signum: int, message: str):
        super().__init__(message)
        self.signum = signum
        self.exit_code = 128 + signum


def interrupted(signum: int, frames_done: int | None = None,
                frames_total: int | None = None) -> Interrupted:
    """The one wording of a stop: how many frames of a range are complete, or that nothing is."""
    name = signal.Signals(signum).name
    if frames_total:
        return Interrupted(signum, (
            f"{name} after {frames_done} of {frames_total} frame(s) were rendered; "
            "each frame render.json lists as done is complete, nothing else was written (this "
            "run's partial files were removed); --resume renders the rest"))
    return Interrupted(signum, f"{name} before the render was complete; nothing was "
                               "written (this run's partial files were removed)")


class Stopped(BaseException):
    """A signal outside a render (see started()). Not an Exception, so that no ``except
    Exception`` swallows it, and not a KeyboardInterrupt, which click turns into "Aborted!"
    and exit code 1."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum
        self.exit_code = 128 + signum


def _while_starting(signum: int, frame) -> None:
    # nothing to release or remove yet: the one line, straight to fd 2, and out
    os.write(2, f"interrupted: {signal.Signals(signum).name} while starting; nothing was "
                "written\n".encode())
    os._exit(128 + signum)


_pending: int | None = None  # the signal a Stopped was raised for


def _raise_stopped(signum: int, frame) -> None:
    # also recorded: CPython drops an exception a handler raises inside some of its C code (a
    # module's compile, seen in one start-up of 25 under SIGINT), so stop_on_signals and the
    # program's exit look at pending() too
    global _pending
    _pending = _pending or signum
    raise Stopped(signum)


def pending() -> int | None:
    """The signal that came while the command ran outside a render, if one did."""
    return _pending


def install() -> None:
    """The program's first act: until started(), a signal ends the process at once, 128 + its
    number, with one line (main thread only; idempotent)."""
    if threading.current_thread() is threading.main_thread() and _active is None:
        with held():  # all in as one: a SIGHUP just after SIGTERM's went in waits for its own
            for signum in SIGNALS:
                signal.signal(signum, _while_starting)


def started() -> None:
    """The command runs: from now on a signal outside a render (stop_on_signals) raises
    Stopped wherever the main thread is."""
    if threading.current_thread() is threading.main_thread() and _active is None:
        for signum in SIGNALS:
            signal.signal(signum, _raise_stopped)


class _Stop:
    def __init__(self, worker: bool = False) -> None:
        self.signum: int | None = None
        self.received = 0
        self.deferring = 0
        self.writing = 0
        self.worker = worker
        self.frames_done = 0
        self.frames_total: int | None = None
        self.previous: dict[int, object] = {}

    def handler(self, signum: int, frame) -> None:
        self.received += 1
        if self.worker:
            self.signum = self.signum or signum
            if not self.writing:
                os._exit(128 + signum)  # nothing of this worker's is half-written
            return  # writing(): check() stops it at the next file, then it exits
        if self.signum is not None and not self.deferring:
            raise self.interrupted()  # a second signal: now, not after the write
        self.signum = self.signum or signum

    def interrupted(self) -> Interrupted:
        return interrupted(self.signum, self.frames_done, self.frames_total)


_active: _Stop | None = None


@contextmanager
def stop_on_signals() -> Iterator[None]:
    """Install the handlers for the duration of a render (main thread only: Python delivers
    signals there; elsewhere this does nothing)."""
    global _active
    if threading.current_thread() is not threading.main_thread() or _active is not None:
        yield
        return
    if _pending is not None:  # a signal before the render whose Stopped was lost
        raise Stopped(_pending)
    stop = _Stop()
    for signum in SIGNALS:
        stop.previous[signum] = signal.signal(signum, stop.handler)
    _active = stop
    try:
        yield
    finally:
        _active = None
        for signum, previous in stop.previous.items():
            signal.signal(signum, previous)


def serve_as_worker() -> None:
    """In a worker process, for the rest of its life: a signal ends it at once, or after the
    files it is writing (writing()); then unblock the signals its parent held while it started
    (held()), so one that came meanwhile is handled now."""
    global _active
    _active = _Stop(worker=True)
    for signum in SIGNALS:
        signal.signal(signum, _active.handler)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, SIGNALS)


@contextmanager
def held() -> Iterator[None]:
    """Block the signals in this thread for the block: a process started inside inherits the
    mask, so it starts with them held until its handlers are in place (serve_as_worker), and
    this process gets those that came meanwhile when the block ends."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


@contextmanager
def writing() -> Iterator[None]:
    """A worker is writing files: a signal stops it at the next file (the staging removes the
    partial ones) and it exits when the block ends, whether the files were committed or not."""
    stop = _active
    if stop is None or not stop.worker:
        yield
        return
    stop.writing += 1
    try:
        yield
    finally:
        stop.writing -= 1
        if stop.signum is not None and not stop.writing:
            os._exit(128 + stop.signum)


def stopping() -> int | None:
    """The signal that asked this process to stop, if one did."""
    return _active.signum if _active is not None else None


def received() -> int:
    """How many signals arrived since the handlers were installed (a second one: hurry)."""
    return _active.received if _active is not None else 0


class StopFlag:
    """A stop asked of a thread from elsewhere (stop_when); ``signum`` the signal it stands for."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def set(self, signum: int = signal.SIGTERM) -> None:
        self.signum = self.signum or signum


_local = threading.local()


@contextmanager
def stop_when(flag: StopFlag) -> Iterator[None]:
    """check() in this thread raises Interrupted once ``flag`` is set."""
    previous = getattr(_local, "flag", None)
    _local.flag = flag
    try:
        yield
    finally:
        _local.flag = previous


def check() -> None:
    """Raise Interrupted if a signal arrived (between writes, never inside one)."""
    if _active is not None and _active.signum is not None and not _active.deferring:
        raise _active.interrupted()
    flag = getattr(_local, "flag", None)
    if flag is not None and flag.signum is not None:
        raise interrupted(flag.signum)


_observers: list = []


def progress(frames_done: int, frames_total: int) -> None:
    """The render loop's checkpoint before each frame (and after the last): record how far it
    got (for the message), tell the observers, then check()."""
    if _active is not None:
        _active.frames_done, _active.frames_total = frames_done, frames_total
    for observer in _observers:
        observer(frames_done, frames_total)
    check()


@contextmanager
def observe_frames(observer) -> Iterator[None]:
    """Call ``observer(frames_done, frames_total)`` at each checkpoint (bench soak samples the
    process's memory with it)."""
    _observers.append(observer)
    try:
        yield
    finally:
        _observers.remove(observer)


@contextmanager
def deferred() -> Iterator[None]:
    """Signals wait until the block ends (moving files into place is not torn apart)."""
    if _active is None:
        yield
        return
    _active.deferring += 1
    try:
        yield
    finally:
        _active.deferring -= 1
