"""Atomic output: every file is written under a temporary name in the output folder and all of
them are renamed into place only when the whole render has succeeded.

Temporary names are ``.NAME.partial-PID@HOST.EXT`` (the extension last: OpenImageIO picks the
format from it). The host is there because render nodes often share one output folder: a
partial file is stale only when its process is gone, and that can be known only on its host."""

from __future__ import annotations

import os
import re
import socket
import tempfile
from collections import Counter
from pathlib import Path

from usdrender import log, signals
from usdrender.errors import InputError

# the host's first label, in characters that cannot be confused with the name around it
HOST = re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname().split(".")[0]) or "localhost"
_PARTIAL = re.compile(r"^\.(?P<name>.+)\.partial-(?P<pid>\d+)(?:@(?P<host>[A-Za-z0-9-]+))?"
                      r"(?P<rest>\..*)?$")


def check_output_dir(path: Path) -> Path:
    """Prove, before any rendering, that the folder exists or can be made and is writable,
    without leaving anything behind (the folder itself is made when files are written)."""
    probe_dir = path
    try:
        while not probe_dir.exists():
            if probe_dir.parent == probe_dir:
                break
            probe_dir = probe_dir.parent
    except OSError as exc:  # a name longer than the file system takes (ENAMETOOLONG), a loop
        raise InputError(f"{path}: cannot be the output folder ({exc.strerror})") from None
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


def partial_name(final: Path, pid: int | None = None, tag: str = "") -> Path:
    """Where ``final`` is written until it is complete (``tag`` for the previous version kept
    while a commit runs)."""
    pid = os.getpid() if pid is None else pid
    return final.with_name(f".{final.stem}.partial-{pid}@{HOST}{tag}{final.suffix}")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process: alive
        return True
    return True


def remove_stale_partials(folders) -> list[Path]:
    """Remove partial files in ``folders`` left by processes of this host that no longer run
    (a ``kill -9``, a power cut), and name them in a warning. Other hosts' are left alone."""
    removed = []
    for folder in dict.fromkeys(Path(f) for f in folders):
        try:
            entries = list(os.scandir(folder))
        except OSError:
            continue
        for entry in entries:
            m = _PARTIAL.match(entry.name)
            if not m or (m["host"] or HOST) != HOST or int(m["pid"]) == os.getpid() or \
                    _alive(int(m["pid"])) or not entry.is_file(follow_symlinks=False):
                continue
            try:
                os.unlink(entry.path)
            except OSError:
                continue
            removed.append(Path(entry.path))
    if removed:
        shown = ", ".join(str(p) for p in removed[:5]) + (f" and {len(removed) - 5} more"
                                                         if len(removed) > 5 else "")
        log.warn(f"removed {len(removed)} partial file(s) left by renders that were killed: {shown}")
    return removed


class Staging:
    """Collects temporary files and renames them all on commit (or removes them on abort)."""

    def __init__(self, folder: Path):
        self.folder = folder
        # final paths as strings (each one's temporary name follows from it): a frame range
        # keeps thousands until the commit, and Path objects cost several times as much
        self._pending: list[str] = []

    def temp_path(self, name: str) -> Path:
        signals.check()  # a signal stops the render here: after one write, before the next
        # normalized: a name that usdrender.output.paths let through ("a/../b.exr") stays inside,
        # and makes no folder on its way
        final = Path(name) if os.path.isabs(name) else self.folder / os.path.normpath(name)
        final = Path(os.path.normpath(final)) if final.is_absolute() else final
        try:
            final.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"{final.parent}: cannot create output folder ({exc.strerror})") from None
        self._pending.append(str(final))
        temp = partial_name(final)
        try:
            # a name of this process's own is a leftover of an earlier process with the same
            # id, or a link planted to redirect the write (OpenImageIO follows links): gone
            # before anything is written under it
            if os.path.lexists(temp):
                os.unlink(temp)
        except OSError as exc:
            raise InputError(f"{temp}: cannot replace this temporary file ({exc.strerror})") from None
        return temp

    def write_bytes(self, name: str, data: bytes) -> Path:
        """Write ``name`` (under its temporary name) as a new file that no link can redirect."""
        temp = self.temp_path(name)
        final = self.last_final()
        try:
            fd = os.open(temp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW
                         | getattr(os, "O_CLOEXEC", 0), 0o644)
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
        except OSError as exc:
            temp.unlink(missing_ok=True)
            raise InputError(f"{final}: cannot write ({exc.strerror}); nothing was written") from None
        return temp

    def last_final(self) -> Path:
        """The final path of the file temp_path gave last."""
        return Path(self._pending[-1])

    def pending(self) -> list[tuple[Path, Path]]:
        """(temporary, final) paths of the files written so far."""
        return [(partial_name(Path(final)), Path(final)) for final in self._pending]

    def commit(self) -> list[Path]:
        """Move every file into place, or none: a final name that cannot take its file (a
        folder there, a file another user owns in a sticky folder) puts back what was moved."""
        twice = {f for f, n in Counter(self._pending).items() if n > 1}
        clash = next((f for f in self._pending if f in twice or os.path.isdir(f)), None)
        if clash is not None:
            self.abort()
            what = "is a folder" if os.path.isdir(clash) else "is the name of two outputs"
            raise InputError(f"{clash}: {what}; nothing was written")
        moved: list[Path] = []
        kept: list[tuple[Path, Path]] = []  # (previous version, its final name)
        with signals.deferred():
            try:
                for final in map(Path, self._pending):
                    if os.path.lexists(final):
                        previous = partial_name(final, tag=".previous")
                        os.replace(final, previous)
                        kept.append((previous, final))
                    os.replace(partial_name(final), final)
                    moved.append(final)
            except OSError as exc:
                for final in moved:
                    final.unlink(missing_ok=True)
                for previous, final in kept:
                    os.replace(previous, final)
                self.abort()
                raise InputError(f"{exc.filename}: cannot move the output into place "
                                 f"({exc.strerror}); nothing was written") from None
            for previous, _ in kept:
                previous.unlink(missing_ok=True)
        self._pending.clear()
        return moved

    def abort(self) -> None:
        for final in self._pending:
            partial_name(Path(final)).unlink(missing_ok=True)
        self._pending.clear()

    def __enter__(self) -> Staging:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            self.abort()
