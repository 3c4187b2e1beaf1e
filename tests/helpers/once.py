"""A folder made once per test run and shared by pytest-xdist's workers: a module-scoped
fixture is made again in every worker that runs one of its tests, and xdist often splits a
module's tests between workers (docs/testing.md, Keeping the suite fast)."""

from __future__ import annotations

import fcntl
import os
from collections.abc import Callable
from pathlib import Path

import pytest


def made_once(tmp_path_factory: pytest.TempPathFactory, name: str,
              make: Callable[[Path], object]) -> Path:
    """The folder ``name`` that ``make(folder)`` writes, made by the first worker to ask for it
    while the others wait on a lock, then read by all: the tests that share it must copy what
    they change. A ``make`` that raises leaves no mark, so the next worker tries again (and
    fails the same way, naming its own test)."""
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # one run's workers share its numbered folder
    folder, done = root / "once" / name, root / "once" / f"{name}.done"
    folder.parent.mkdir(parents=True, exist_ok=True)
    with open(root / "once" / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.exists():
            make(folder)
            done.touch()
    return folder
