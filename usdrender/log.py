"""Warnings and progress on stderr, collected so render.json can list them and --strict can
turn the ones about bad input into an error. ``configure`` sets the command line's -q, -v and
--log-file: quiet keeps only errors on the terminal, verbose adds detail lines, and the log
file gets every message with its time."""

from __future__ import annotations

import time

from rich.console import Console
from rich.text import Text

from usdrender.errors import InputError

# Messages carry user text (paths, prim names, flag values): rich must read none of it as
# emoji (":smile:") or markup ("[red]"), so emoji is off here and messages are printed as Text.
console = Console(stderr=True, highlight=False, emoji=False)
_settings = {"quiet": False, "verbose": False, "strict": False}
_log_file = None
_warnings: list[tuple[str, bool]] = []
_once = False  # within a render, a message already given is not repeated
_seen = 0  # how many of _warnings new_warnings() has handed out


def reset() -> None:
    """Forget every warning and setting (a process that runs several commands: the tests)."""
    global _once, _seen
    _warnings.clear()
    _once = False
    _seen = 0
    _settings.update(quiet=False, verbose=False, strict=False)


def begin_render() -> None:
    """Start collecting this render's warnings; repeats (the next frame meeting the same
    problem) are given once until take_warnings()."""
    global _once, _seen
    _warnings.clear()
    _once = True
    _seen = 0


def warn(message: str, bad_input: bool = False) -> None:
    """``bad_input``: the stage itself is wrong (skipped prims, broken references). A message
    already given (the same problem met again in the next frame) is not repeated."""
    if _once and (message, bad_input) in _warnings:
        return
    _warnings.append((message, bad_input))
    _to_file("warning", message)
    # under --strict, bad input stops the render and plan.strict_check's error names it: this
    # warning would say what is done instead ("its fallback is used"), which does not happen
    if not _settings["quiet"] and not (bad_input and _settings["strict"]):
        say("warning:", "yellow", message)


def say(label: str, style: str, message: str) -> None:
    """One line on the terminal: a coloured ``label``, then ``message`` exactly as given."""
    console.print(Text.assemble((label, style), " ", message), soft_wrap=True)


def print_table(table, stderr: bool = False) -> None:
    """A rich Table whole. On a terminal it fits the terminal's width, a cell too long for its
    column folding onto the next line instead of being cut with "..."; anywhere else (a pipe,
    a file) it is as wide as its longest row and title, so no cell is wrapped or cut. Cells
    are plain text: paths and prim names are never read as markup or emoji."""
    from rich.cells import cell_len

    for column in table.columns:
        column.overflow = "fold"
    out = Console(stderr=stderr, markup=False, emoji=False, highlight=False)
    if not out.is_terminal:
        natural = Console(width=1_000_000).measure(table).maximum
        title = cell_len(str(table.title)) if table.title else 0
        out = Console(stderr=stderr, markup=False, emoji=False, highlight=False,
                      width=max(natural, title, 1))
    out.print(table)


def info(message: str) -> None:
    _to_file("info", message)
    if not _settings["quiet"]:
        console.print(message, soft_wrap=True, markup=False)


def detail(message: str) -> None:
    """A line shown with -v (and always written to the log file)."""
    _to_file("detail", message)
    if _settings["verbose"] and not _settings["quiet"]:
        console.print(message, soft_wrap=True, markup=False)


def error(message: str) -> None:
    _to_file("error", message)


def configure(quiet: bool = False, verbose: bool = False, log_file: str | None = None,
              strict: bool = False) -> None:
    """The command line's -q, -v, --log-file and --strict (see warn)."""
    global _log_file
    _settings.update(quiet=quiet, verbose=verbose, strict=strict)
    if log_file is not None:
        try:
            _log_file = open(log_file, "a", buffering=1)  # noqa: SIM115  (open for the process)
        except OSError as exc:
            raise InputError(f"--log-file {log_file}: cannot write it ({exc.strerror})") from None


def _to_file(kind: str, message: str) -> None:
    if _log_file is not None:
        _log_file.write(f"{time.strftime('%Y-%m-%dT%H:%M:%S')} {kind}: {message}\n")


def given_warnings() -> list[str]:
    return [m for m, _ in _warnings]


def bad_input_warnings() -> list[str]:
    return [m for m, bad in _warnings if bad]


def new_warnings() -> list[str]:
    """The warnings given since the last call (a frame's own), keeping the render's list."""
    global _seen
    out = [m for m, _ in _warnings[_seen:]]
    _seen = len(_warnings)
    return out


def take_warnings() -> list[str]:
    """Return and clear the warnings collected so far (and end a render's de-duplication)."""
    global _once, _seen
    out = [m for m, _ in _warnings]
    _warnings.clear()
    _once = False
    _seen = 0
    return out
