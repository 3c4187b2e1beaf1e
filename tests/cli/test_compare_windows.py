"""`usdrender compare` on EXRs whose data windows do not start at the display window's origin:
pixels are compared where they lie in the frame (the display window), not by array index."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
from helpers.cli import invoke

W, H = 32, 16  # the display window of every image here


def frame() -> np.ndarray:
    """A W x H RGB frame, black outside the box (4, 2)-(27, 13) and a gradient inside."""
    rgb = np.zeros((H, W, 3), np.float32)
    ys, xs = np.mgrid[2:14, 4:28]
    rgb[2:14, 4:28] = np.stack([xs / W, ys / H, np.full(xs.shape, 0.5)], -1)
    return rgb


def write(path: Path, pixels: np.ndarray, x: int = 0, y: int = 0) -> Path:
    """An EXR of ``pixels`` whose data window starts at (x, y) in a W x H display window."""
    h, w, c = pixels.shape
    spec = oiio.ImageSpec(w, h, c, "float")
    spec.x, spec.y = x, y
    spec.full_x, spec.full_y, spec.full_width, spec.full_height = 0, 0, W, H
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec) and out.write_image(np.ascontiguousarray(pixels)), oiio.geterror()
    out.close()
    return path


def compare(a: Path, b: Path) -> tuple[int, dict]:
    result = invoke("compare", a, b, "--json")
    return result.returncode, json.loads(result.stdout) if result.stdout.strip() else {}


def test_a_cropped_data_window_matches_the_full_frame(tmp_path):
    full = write(tmp_path / "full.exr", frame())
    cropped = write(tmp_path / "cropped.exr", frame()[2:14, 4:28], x=4, y=2)
    code, doc = compare(full, cropped)
    assert code == 0, doc
    (result,) = doc["results"]
    assert result["status"] == "pass" and result["resolution"] == [W, H]
    assert result["metrics"]["max_abs"] == 0


def test_the_same_pixels_at_another_origin_differ(tmp_path):
    """Equal arrays, but the test's data window starts 2 pixels to the right: the frames differ
    (compared by array index they would pass)."""
    box = frame()[2:14, 4:28]
    code, doc = compare(write(tmp_path / "ref.exr", box, x=4, y=2),
                        write(tmp_path / "test.exr", box, x=6, y=2))
    assert code == 2, doc
    assert doc["results"][0]["status"] == "fail" and doc["results"][0]["metrics"]["max_abs"] > 0.1


def test_a_data_window_beyond_the_display_window_is_refused_naming_both(tmp_path):
    overscan = write(tmp_path / "overscan.exr", np.zeros((H, W + 4, 3), np.float32), x=-2)
    result = invoke("compare", write(tmp_path / "full.exr", frame()), overscan)
    assert result.returncode == 4, result.stdout + result.stderr
    assert (f"{overscan}: data window (-2, 0)-(33, 15) reaches outside the display window "
            "(0, 0)-(31, 15); only a data window inside the display window can be compared") \
        in result.stdout, result.stdout
