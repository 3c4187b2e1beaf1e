"""The frame-range options checked before anything is opened (one line, exit 2)."""

from __future__ import annotations

from usdrender.batch.progress import MODES
from usdrender.errors import InputError

MAX_WORKERS = 256


def check_batch_options(frames: str | None, workers: int, scheduler: str | None, chunk: int,
                        progress: str, resume: bool) -> str | None:
    """The Dask scheduler to use, if any."""
    from usdrender.batch.distributed import scheduler_address

    if not 1 <= workers <= MAX_WORKERS:
        raise InputError(f"--workers {workers}: expected 1 to {MAX_WORKERS} worker processes")
    if chunk < 1:
        raise InputError(f"--chunk {chunk}: expected 1 or more frames per task")
    if progress not in MODES:
        raise InputError(f"--progress {progress}: expected one of {', '.join(MODES)}")
    address = scheduler_address(scheduler) if scheduler or workers == 1 else None
    if (workers > 1 or address or resume) and not frames:
        what = "--workers" if workers > 1 else "--scheduler" if address else "--resume"
        if what != "--scheduler" or scheduler:
            raise InputError(f"{what} needs a frame range (--frames)")
        address = None  # $DASK_SCHEDULER_ADDRESS applies to frame ranges only
    if workers > 1 and scheduler:
        raise InputError("--workers and --scheduler: choose local workers or a Dask scheduler")
    return address
