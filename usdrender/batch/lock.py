"""One render per output folder: a lock file names the render holding it; a second render into
the same folder (a single frame, a frame range or a sweep's variant) is refused, naming the
first, instead of mixing files. The lock is an advisory ``flock`` on ``.usdrender.lock``, held
by its process alone: after a ``kill -9`` the file stays but nobody holds it, and the next
render takes it.

The lock file is opened without following a symbolic link (``O_NOFOLLOW``) and only when it is
a plain file: a link planted under its name would otherwise have its target, anywhere on disk,
overwritten with the lock's JSON. Such a name is refused (exit 2) and left as it is."""

from __future__ import annotations

import errno
import fcntl
import json
import os
import socket
import stat
import time
from pathlib import Path

from usdrender.errors import InputError

LOCK_NAME = ".usdrender.lock"
# O_NONBLOCK: a FIFO planted under the lock's name must not hang the open; O_NOCTTY: nor a
# terminal device become ours
_OPEN_FLAGS = (os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_NOCTTY
               | getattr(os, "O_CLOEXEC", 0))


class FolderLock:
    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self.fd: int | None = None
        self._made: list[Path] = []  # folders this lock created, removed again when left empty

    def acquire(self) -> FolderLock:
        self._make_folder()
        try:
            fd = self._open()
        except BaseException:
            self._remove_made_folders()
            raise
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = self._holder(fd)
            os.close(fd)
            self._remove_made_folders()
            raise InputError(f"{self.folder}: another render is writing this folder ({holder}); "
                             "wait for it or choose another -o") from None
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                      "started": time.strftime("%Y-%m-%dT%H:%M:%S")}).encode(), 0)
        except OSError as exc:  # a full disk: nothing else could be written either
            self.fd = fd
            self.release()
            raise InputError(f"{self.path}: cannot write the output folder's lock file "
                             f"({exc.strerror})") from None
        self.fd = fd
        return self

    def _make_folder(self) -> None:
        """Make the folder (and missing parents), remembering which, so that a render refused
        before it wrote anything leaves no folder behind."""
        missing = []
        folder = self.folder
        while not os.path.lexists(folder) and folder.parent != folder:
            missing.append(folder)
            folder = folder.parent
        for path in reversed(missing):
            try:
                path.mkdir()
            except FileExistsError:  # made meanwhile by another render: not ours to remove
                continue
            except OSError as exc:
                self._remove_made_folders()
                raise InputError(f"{path}: cannot create output folder ({exc.strerror})") from None
            self._made.append(path)

    def _open(self) -> int:
        try:
            fd = os.open(self.path, _OPEN_FLAGS, 0o644)
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise InputError(f"{self.path}: is a symbolic link, not usdrender's lock file; "
                                 "nothing was written (remove it to render into this folder)") from None
            raise InputError(f"{self.path}: cannot open the output folder's lock file "
                             f"({exc.strerror})") from None
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise InputError(f"{self.path}: is not a plain file, not usdrender's lock file; nothing "
                             "was written (remove it to render into this folder)")
        return fd

    @staticmethod
    def _holder(fd: int) -> str:
        try:
            info = json.loads(os.pread(fd, 4096, 0).decode() or "{}")
            return f"process {info['pid']} on {info['host']}, since {info['started']}"
        except (OSError, ValueError, KeyError, TypeError):
            return "a process that holds its lock"

    def release(self) -> None:
        """Remove the lock file, then let go of it (a render that opened it meanwhile fails its
        non-blocking lock before this and refuses; one that starts after makes a new file).
        Only our own file is removed: whatever replaced it under its name is left alone."""
        if self.fd is None:
            return
        try:
            mine, there = os.fstat(self.fd), os.lstat(self.path)
            if (mine.st_dev, mine.st_ino) == (there.st_dev, there.st_ino):
                os.unlink(self.path)
        except OSError:
            pass
        fcntl.flock(self.fd, fcntl.LOCK_UN)
        os.close(self.fd)
        self.fd = None
        self._remove_made_folders()

    def _remove_made_folders(self) -> None:
        for path in reversed(self._made):
            try:
                path.rmdir()  # only when empty: a render that wrote anything keeps its folder
            except OSError:
                break
        self._made.clear()

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
