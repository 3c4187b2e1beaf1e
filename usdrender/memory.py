"""Process-wide memory settings for a batch renderer's large, short-lived numpy arrays.

Scene extraction allocates and frees hundreds of megabytes of temporaries per frame. Two
defaults make that cost more in the kernel than in numpy (measured in docs/benchmarks.md):
- numpy asks for transparent huge pages (madvise) on every array over 4 MiB; where the kernel's
  THP ``defrag`` setting is ``madvise`` (a common default) each such first touch compacts
  memory synchronously, and the 2 MiB pages are zeroed whole;
- glibc returns large blocks to the kernel on free (mmap'ed above 128 KiB to 32 MiB), so the
  next frame's arrays fault their pages in again.
"""

from __future__ import annotations

import ctypes
import ctypes.util

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_KEEP = 1 << 30  # blocks up to 1 GiB come from, and go back to, the heap


def tune_for_batch() -> None:
    """Keep freed memory for reuse and use normal pages. Safe to call more than once; a
    platform without these knobs is left as it is."""
    try:
        from numpy._core import multiarray
    except ImportError:  # numpy < 2
        from numpy.core import multiarray  # type: ignore[no-redef]
    setter = getattr(multiarray, "_set_madvise_hugepage", None)
    if setter is not None:
        setter(False)
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name) if name else None
        mallopt = libc.mallopt if libc is not None else None
    except (OSError, AttributeError):
        mallopt = None
    if mallopt is not None:
        mallopt(_M_MMAP_THRESHOLD, _KEEP)
        mallopt(_M_TRIM_THRESHOLD, _KEEP)
