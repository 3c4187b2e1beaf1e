"""Warnings and progress on stderr, collected so render.json can list them and --strict can
turn the ones about bad input into an error."""

from __future__ import annotations

from rich.console import Console

console = Console(stderr=True, highlight=False)
_warnings: list[tuple[str, bool]] = []
_once = False  # within a render, a message already given is not repeated
_seen = 0  # how many of _warnings new_warnings() has handed out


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
    console.print(f"[yellow]warning:[/yellow] {message}", soft_wrap=True, markup=True,
                  highlight=False)


def info(message: str) -> None:
    console.print(message, soft_wrap=True, markup=False)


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
