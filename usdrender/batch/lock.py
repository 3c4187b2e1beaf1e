"""One run per output folder: a lock file names the run holding it; a second run into the same
folder is refused, naming the first, instead of mixing frames. The lock is an advisory
``flock`` on ``.usdrender.lock``, held by its process alone: after a ``kill -9`` the file stays
but nobody holds it, and the next run takes it."""

from __future__ import annotations

import fcntl
import json
import os
import socket
import time
from pathlib import Path

from usdrender.errors import InputError

LOCK_NAME = ".usdrender.lock"


class FolderLock:
    def __init__(self, folder: Path):
        self.path = folder / LOCK_NAME
        self.fd: int | None = None

    def acquire(self) -> FolderLock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = self._holder(fd)
            os.close(fd)
            raise InputError(f"{self.path.parent}: another render is writing this folder ({holder}); "
                             "wait for it or choose another -o") from None
        os.ftruncate(fd, 0)
        os.write(fd, json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                 "started": time.strftime("%Y-%m-%dT%H:%M:%S")}).encode())
        self.fd = fd
        return self

    @staticmethod
    def _holder(fd: int) -> str:
        try:
            info = json.loads(os.pread(fd, 4096, 0).decode() or "{}")
            return f"process {info['pid']} on {info['host']}, since {info['started']}"
        except (OSError, ValueError, KeyError):
            return "a process that holds its lock"

    def release(self) -> None:
        """Remove the lock file, then let go of it (a run that opened it meanwhile fails its
        non-blocking lock before this and refuses; one that starts after makes a new file)."""
        if self.fd is not None:
            self.path.unlink(missing_ok=True)
            fcntl.flock(self.fd, fcntl.LOCK_UN)
            os.close(self.fd)
            self.fd = None

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
