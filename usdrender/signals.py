"""SIGTERM, SIGHUP and SIGINT during a render: stop after the current write, leave no partial
file, say what was complete, exit 128 + the signal number.

The handler only records the signal; the render calls check() between writes (Staging does it
before each file), so an image is never cut off half-way. A second signal stops at once (the
staging context still removes the partial files), except while files are being moved into
place (deferred()), which is short and must not be torn. Handlers are installed by the command
line around a render (stop_on_signals); check() is a no-op without them, so library callers
keep Python's own behaviour."""

from __future__ import annotations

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


class _Stop:
    def __init__(self) -> None:
        self.signum: int | None = None
        self.deferring = 0
        self.frames_done = 0
        self.frames_total: int | None = None
        self.previous: dict[int, object] = {}

    def handler(self, signum: int, frame) -> None:
        if self.signum is not None and not self.deferring:
            raise self.interrupted()  # a second signal: now, not after the write
        self.signum = self.signum or signum

    def interrupted(self) -> Interrupted:
        name = signal.Signals(self.signum).name
        if self.frames_total:
            return Interrupted(self.signum, (
                f"{name} after {self.frames_done} of {self.frames_total} frame(s) were rendered; "
                "each frame render.json lists as done is complete, nothing else was written (this "
                "run's partial files were removed); --resume renders the rest"))
        return Interrupted(self.signum, f"{name} before the render was complete; nothing was "
                                        "written (this run's partial files were removed)")


_active: _Stop | None = None


@contextmanager
def stop_on_signals() -> Iterator[None]:
    """Install the handlers for the duration of a render (main thread only: Python delivers
    signals there; elsewhere this does nothing)."""
    global _active
    if threading.current_thread() is not threading.main_thread() or _active is not None:
        yield
        return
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


def check() -> None:
    """Raise Interrupted if a signal arrived (between writes, never inside one)."""
    if _active is not None and _active.signum is not None and not _active.deferring:
        raise _active.interrupted()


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
