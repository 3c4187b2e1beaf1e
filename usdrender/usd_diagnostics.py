"""USD's own C++ diagnostics (TF_WARN, TF_RUNTIME_ERROR, coding errors), which its library writes
straight to the process's stderr, routed through usdrender's warnings instead: captured from
file descriptor 2 around the USD calls, stripped of USD's source locations, given once, kept in
render.json and counted by --strict like any other problem with the stage."""

from __future__ import annotations

import os
import re
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager

from usdrender import log

_LINE = re.compile(r"^(?P<kind>Warning|Error|Coding Error|Runtime Error|Fatal Error|Status): "
                   r"(?:in \S+ at line \d+ of \S+ -- )?(?P<message>.*)$")
_CONTEXT = re.compile(r"\s*\((?:instantiating stage|recomposing stage|.*?stage @).*\)\s*$")


def messages(text: str) -> list[tuple[str, str]]:
    """(kind, message) for each diagnostic in captured text; continuation lines are joined."""
    out: list[list[str]] = []
    for line in text.splitlines():
        m = _LINE.match(line.strip())
        if m:
            out.append([m["kind"], m["message"]])
        elif out and line.strip():
            out[-1][1] += " " + line.strip()
    return [(kind, _CONTEXT.sub("", " ".join(message.split()))) for kind, message in out]


def _real_stderr() -> bool:
    try:
        return sys.stderr.fileno() == 2
    except (AttributeError, OSError, ValueError):
        return False


_terminal = None  # a copy of the terminal's stderr that captures leave alone


def terminal():
    """usdrender's own stream to the terminal: a duplicate of fd 2 made once, so that what
    usdrender writes (from any thread) never lands in a capture."""
    global _terminal
    if _terminal is None:
        _terminal = os.fdopen(os.dup(2), "w", buffering=1)
    return _terminal


@contextmanager
def captured() -> Iterator[None]:
    """Capture what is written to fd 2 during the block and hand it to log.warn."""
    if not _real_stderr():  # under a test runner's captured streams USD's output goes elsewhere
        yield
        return
    log.console.file = terminal()
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            report(sink.read().decode("utf-8", errors="replace"))


def report(text: str) -> None:
    """Each diagnostic once, unless usdrender already warned about the same thing."""
    given = log.given_warnings()
    for kind, message in messages(text):
        bare = re.sub(r"^In <[^>]*>: ", "", message)
        if not bare or any(bare in g for g in given):
            continue
        log.warn(f"USD {kind.lower()}: {message}", bad_input=kind != "Status")
