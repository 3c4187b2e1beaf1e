"""Atomic output: every file is written under a temporary name in the output folder and all of
them are renamed into place only when the whole render has succeeded."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from usdrender.errors import InputError


def check_output_dir(path: Path) -> Path:
    """Prove, before any rendering, that the folder exists or can be made and is writable,
    without leaving anything behind (the folder itself is made when files are written)."""
    probe_dir = path
    while not probe_dir.exists():
        if probe_dir.parent == probe_dir:
            break
        probe_dir = probe_dir.parent
    if not probe_dir.is_dir():
        what = "output path" if probe_dir == path else f"{probe_dir} (a parent of the output folder)"
        raise InputError(f"{path}: {what} exists and is not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".usdrender-probe-", dir=probe_dir)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise InputError(f"{path}: output folder is not writable ({exc.strerror})") from None
    return path


class Staging:
    """Collects temporary files and renames them all on commit (or removes them on abort)."""

    def __init__(self, folder: Path):
        self.folder = folder
        self._pending: list[tuple[Path, Path]] = []

    def temp_path(self, name: str) -> Path:
        final = self.folder / name
        try:
            final.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"{final.parent}: cannot create output folder ({exc.strerror})") from None
        # keep the extension last: OpenImageIO picks the format from it
        temp = final.with_name(f".{final.stem}.partial-{os.getpid()}{final.suffix}")
        self._pending.append((temp, final))
        return temp

    def pending(self) -> list[tuple[Path, Path]]:
        """(temporary, final) paths of the files written so far."""
        return list(self._pending)

    def commit(self) -> list[Path]:
        done = []
        for temp, final in self._pending:
            os.replace(temp, final)
            done.append(final)
        self._pending.clear()
        return done

    def abort(self) -> None:
        for temp, _ in self._pending:
            temp.unlink(missing_ok=True)
        self._pending.clear()

    def __enter__(self) -> Staging:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            self.abort()
