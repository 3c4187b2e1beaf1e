"""Warnings and progress on stderr, collected so render.json can list them and --strict can
turn the ones about bad input into an error."""

from __future__ import annotations

from rich.console import Console
from rich.markup import escape

console = Console(stderr=True, highlight=False)
_warnings: list[tuple[str, bool]] = []
_once = False  # within a render, a message already given is not repeated


def begin_render() -> None:
    """Start collecting this render's warnings; repeats (the next frame meeting the same
    problem) are given once until take_warnings()."""
    global _once
    _warnings.clear()
    _once = True


def warn(message: str, bad_input: bool = False) -> None:
    """``bad_input``: the stage itself is wrong (skipped prims, broken references). A message
    already given (the same problem met again in the next frame) is not repeated."""
    if _once and (message, bad_input) in _warnings:
        return
    _warnings.append((message, bad_input))
    console.print(f"[yellow]warning:[/yellow] {escape(message)}", soft_wrap=True, markup=True,
                  highlight=False)


def info(message: str) -> None:
    console.print(message, soft_wrap=True, markup=False)


def bad_input_warnings() -> list[str]:
    return [m for m, bad in _warnings if bad]


def take_warnings() -> list[str]:
    """Return and clear the warnings collected so far (and end a render's de-duplication)."""
    global _once
    out = [m for m, _ in _warnings]
    _warnings.clear()
    _once = False
    return out
