"""Where the shared test assets are."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def _shared_assets() -> Path:
    """The project's shared test assets: $USDRENDER_SHARED_ASSETS, else shared/assets beside
    this checkout, else beside the checkout a local clone was made from (a fresh clone in a
    temporary folder has no shared/ beside it)."""
    if os.environ.get("USDRENDER_SHARED_ASSETS"):
        return Path(os.environ["USDRENDER_SHARED_ASSETS"])
    candidates = [REPO.parent / "shared" / "assets"]
    try:
        origin = subprocess.run(["git", "-C", str(REPO), "config", "--get", "remote.origin.url"],
                                capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        origin = ""
    if origin and "://" not in origin and Path(origin).is_dir():
        candidates.append(Path(origin).resolve().parent / "shared" / "assets")
    return next((c for c in candidates if c.is_dir()), candidates[0])


SHARED_ASSETS = _shared_assets()
