"""Frame specs as usdrecord takes them: `1:10`, `1:10x2`, `1,5,9`, `1:5,10`, `12.5`."""

from __future__ import annotations

import re
from pathlib import Path

from usdrender.errors import InputError

_RANGE = re.compile(r"^\s*(-?\d+(?:\.\d+)?)\s*(?::\s*(-?\d+(?:\.\d+)?)\s*(?:x\s*(\d+(?:\.\d+)?))?)?\s*$")
MAX_FRAMES = 100_000


def parse_frames(spec: str) -> list[float]:
    frames: list[float] = []
    for part in spec.split(","):
        m = _RANGE.match(part)
        if not m:
            raise InputError(f"--frames {spec}: {part.strip()!r} is not a frame, START:END or "
                             "START:ENDxSTRIDE")
        start = float(m.group(1))
        if m.group(2) is None:
            frames.append(start)
            continue
        end, stride = float(m.group(2)), float(m.group(3) or 1)
        if stride <= 0:
            raise InputError(f"--frames {spec}: the stride must be positive")
        if end < start:
            raise InputError(f"--frames {spec}: {part.strip()!r} ends before it starts")
        count = int((end - start) / stride + 1e-9) + 1
        if len(frames) + count > MAX_FRAMES:
            raise InputError(f"--frames {spec}: more than {MAX_FRAMES} frames")
        frames.extend(start + i * stride for i in range(count))
    return list(dict.fromkeys(frames))


def frame_suffix(frame: float, padding: int) -> str:
    """`0001` for whole frames, `0001.250` for sub-frames."""
    whole = int(frame // 1)
    text = f"{whole:0{padding}d}" if whole >= 0 else f"-{-whole:0{padding}d}"
    frac = frame - whole
    if abs(frac) > 1e-9:
        text += "." + f"{frac:.3f}"[2:]
    return text


def expand_frame_tokens(name: str, frame: float, padding: int, numbered: bool) -> str:
    """husk-style $F / $F4 and #### in product names; in a frame range (``numbered``) a name
    without a token gets the frame number before its extension."""
    out, n = re.subn(r"\$F(\d?)", lambda m: frame_suffix(frame, int(m.group(1) or 1)), name)
    out, k = re.subn(r"#+", lambda m: frame_suffix(frame, len(m.group(0))), out)
    path = Path(name)
    if n or k or not numbered or not path.name or path.name == "..":
        return out  # (a name that is not a file's is refused by usdrender.output.paths)
    return str(path.with_name(f"{path.stem}.{frame_suffix(frame, padding)}{path.suffix}"))
