"""Progress of a frame range, as render farms and terminals expect it:

- ``bar``: a rich progress bar (frames, last frame time, ETA) on a terminal;
- ``json``: one JSON object per line on stderr per event, for farm managers;
- ``alf``: ``ALF_PROGRESS n%`` lines, as Tractor and husk print them;
- ``none``: nothing (``-q``).
``auto`` is the bar on a terminal and nothing elsewhere."""

from __future__ import annotations

import json
import time
from typing import Literal

Mode = Literal["auto", "bar", "json", "alf", "none"]
MODES = ("auto", "bar", "json", "alf", "none")


class Progress:
    """Events of a batch; the base class reports nothing."""

    def __init__(self, total: int):
        self.total, self.done, self.failed, self.skipped = total, 0, 0, 0
        self.started = time.monotonic()

    @property
    def finished(self) -> int:
        return self.done + self.failed + self.skipped

    def start(self) -> None:
        self.emit({"event": "start", "frames": self.total})

    def frame(self, number: float, status: str, ms: float | None = None,
              error: str | None = None) -> None:
        """status: done, failed or skipped (already complete, with --resume)."""
        setattr(self, status, getattr(self, status) + 1)
        event = {"event": "frame", "frame": number, "status": status,
                 "finished": self.finished, "frames": self.total}
        if ms is not None:
            event["ms"] = round(ms, 1)
        if error is not None:
            event["error"] = error
        self.emit(event)

    def finish(self) -> None:
        self.emit({"event": "finish", "done": self.done, "failed": self.failed,
                   "skipped": self.skipped, "seconds": round(time.monotonic() - self.started, 3)})

    def emit(self, event: dict) -> None:
        pass

    def close(self) -> None:
        pass


def _write(line: str) -> None:
    """To the terminal's stderr (usdrender's console stream, which USD captures leave alone)."""
    from usdrender import log

    stream = log.console.file
    stream.write(line + "\n")
    stream.flush()


class JsonProgress(Progress):
    def emit(self, event: dict) -> None:
        _write(json.dumps({"time": round(time.time(), 3), **event}, separators=(",", ":")))


class AlfProgress(Progress):
    """Tractor's (and husk's) convention: a line `ALF_PROGRESS n%` as the job advances."""

    def emit(self, event: dict) -> None:
        if event["event"] in ("start", "frame"):
            _write(f"ALF_PROGRESS {int(100 * self.finished / max(self.total, 1))}%")


class BarProgress(Progress):
    """A rich bar: frames finished of total, the last frame's time, and the ETA."""

    def __init__(self, total: int):
        super().__init__(total)
        from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeRemainingColumn
        from rich.progress import Progress as Bar

        from usdrender import log

        self.bar = Bar(TextColumn("frames"), BarColumn(), MofNCompleteColumn(),
                       TextColumn("{task.fields[last]}"), TimeRemainingColumn(),
                       console=log.console, transient=False)
        self.task = self.bar.add_task("render", total=total, last="")

    def start(self) -> None:
        self.bar.start()

    def frame(self, number: float, status: str, ms: float | None = None,
              error: str | None = None) -> None:
        super().frame(number, status, ms, error)
        last = f"frame {number:g}: {ms / 1000:.2f} s" if ms is not None else f"frame {number:g} {status}"
        self.bar.update(self.task, completed=self.finished, last=last)

    def close(self) -> None:
        self.bar.stop()


def make_progress(mode: str, total: int) -> Progress:
    if mode == "auto":
        from usdrender import log

        mode = "bar" if log.console.is_terminal and total > 1 else "none"
    return {"bar": BarProgress, "json": JsonProgress, "alf": AlfProgress}.get(mode, Progress)(total)
