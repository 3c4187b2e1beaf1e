"""Small synthetic AOV folders for the compare tests: a display gradient, an RGBA beauty,
depth and normals, each of which a test can replace."""

import numpy as np

from usdrender.output.images import write_exr, write_png

H, W = 24, 32


def gradient() -> np.ndarray:
    """A smooth display image with structure (so a flip or a shift changes pixels)."""
    y, x = np.mgrid[0:H, 0:W].astype(np.float32)
    return np.stack([x / (W - 1), y / (H - 1), 0.5 + 0.4 * np.sin(x / 3) * np.cos(y / 4)], -1)


def write_set(folder, png=None, beauty=None, depth=None, normal=None):
    """A folder like a render's: beauty.png, beauty.exr (RGBA), depth.exr (Z), normal.exr."""
    folder.mkdir(parents=True, exist_ok=True)
    rgb = gradient()
    png = rgb if png is None else png
    write_png(folder / "beauty.png", png)
    if beauty is None:
        beauty = np.concatenate([rgb * 3.0, np.ones((H, W, 1), np.float32)], -1)
    write_exr(folder / "beauty.exr", beauty, ("R", "G", "B", "A"), "float")
    if depth is None:
        depth = 5.0 + gradient()[..., :1]
    write_exr(folder / "depth.exr", depth, ("Z",), "float")
    if normal is None:
        normal = np.zeros((H, W, 3), np.float32)
        normal[..., 2] = 1
    write_exr(folder / "normal.exr", normal, ("N.x", "N.y", "N.z"), "half")
    return folder
