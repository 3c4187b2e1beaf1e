"""The contact sheet: one row per variant, one column per AOV (`--sheet beauty,ssao`), each
row labelled with its varying values, written with OpenImageIO.

How a cell shows its AOV:
- `beauty` (and any display image) is beauty.png as written;
- colour EXRs go through the OCIO display and view of the variant's beauty.png;
- normals are 0.5 + 0.5 N;
- any other data AOV (depth, ao, material) is its first channels scaled to the range that AOV
  spans over all the variants (so cells compare), single channels through the magma ramp,
  dark for the smallest value and bright for the largest; non-finite pixels are magenta."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from usdrender.compare.load import Image, load
from usdrender.compare.report import Views, colour_of, magma

CELL_WIDTH = 320  # pixels of the widest cell; wider renders are scaled down to it
MIN_CELL_WIDTH = 192  # narrower ones are scaled up (nearest) so labels fit
LABEL = 22  # the height of a label strip
FONT = 14
BACKGROUND = (0.08, 0.08, 0.08)


def aov_file(folder: Path, aov: str) -> Path | None:
    for name in ("beauty.png",) if aov == "beauty" else (f"{aov}.exr", f"{aov}.png"):
        if (folder / name).is_file():
            return folder / name
    return None


def _ranges(images: dict[tuple[Path, str], Image]) -> dict[str, tuple[float, float]]:
    """The range each data AOV spans over all the variants (from their loaded EXRs)."""
    spans: dict[str, tuple[float, float]] = {}
    for (_, aov), image in images.items():
        if image.kind == "display":
            continue
        values = image.pixels[..., :3]
        finite = values[np.isfinite(values)]
        if finite.size:
            lo, hi = spans.get(aov, (np.inf, -np.inf))
            spans[aov] = (min(lo, float(finite.min())), max(hi, float(finite.max())))
    return {aov: span for aov, span in spans.items() if span[0] < span[1]}


def picture(image: Image, views: Views, data_range: tuple[float, float]) -> np.ndarray:
    if image.kind not in ("colour", "display") and len(image.channels) == 1:
        lo, hi = data_range
        values = (image.pixels[..., 0] - lo) / (hi - lo)
        rgb = magma(values)
        bad = ~np.isfinite(image.pixels[..., 0])
        return np.where(bad[..., None], (1.0, 0.0, 1.0), rgb).astype(np.float32)
    return views.picture(image, data_range)


def _cell(rgb: np.ndarray, width: int) -> np.ndarray:
    h, w = rgb.shape[:2]
    if w < MIN_CELL_WIDTH:
        k = -(-MIN_CELL_WIDTH // w)
        return np.repeat(np.repeat(rgb, k, axis=0), k, axis=1)
    if w <= width:
        return rgb
    roi = oiio.ROI(0, width, 0, max(1, round(h * width / w)), 0, 1, 0, 3)
    return oiio.ImageBufAlgo.resample(_buffer(rgb), roi=roi).get_pixels(oiio.FLOAT)


def _is_display_rgb(image: Image) -> bool:
    """An 8-bit RGB picture (beauty.png), which picture() would hand back as it is."""
    return image.kind == "display" and image.channels == ("R", "G", "B") and image.path.suffix == ".png"


def write_sheet_and_previews(folder: Path, rows: list[tuple[str, Path]],
                             aovs: list[str]) -> tuple[dict, dict]:
    """contact_sheet.png in ``folder`` and the full-size pictures of every (variant, AOV) for the
    HTML index under previews/, as the sheet shows them, from one read of each image; ``rows``:
    (label, variant folder). Returns the sheet's layout (cell size, rows, columns) and
    {variant folder name: {aov: preview path relative to ``folder``}}."""
    folders = [f for _, f in rows]
    images = {(f, aov): load(path) for f in folders for aov in aovs
              if (path := aov_file(f, aov)) is not None}
    ranges = _ranges(images)
    views = Views(colour_of(*folders))
    cells: list[list[np.ndarray | None]] = []
    previews: dict = {}
    for variant in folders:
        previews[variant.name] = {}
        cells.append([])
        for aov in aovs:
            image = images.get((variant, aov))
            if image is None:
                cells[-1].append(None)
                continue
            target = folder / "previews" / variant.name / f"{aov}.png"
            if _is_display_rgb(image):  # the picture is the file itself: copied, not encoded
                rgb = image.pixels
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(image.path, target)
            else:
                rgb = picture(image, views, ranges.get(aov, (0.0, 1.0)))
                _write(_buffer(rgb), target)
            previews[variant.name][aov] = str(target.relative_to(folder))
            cells[-1].append(_cell(rgb, CELL_WIDTH))
    return _write_sheet(folder / "contact_sheet.png", [label for label, _ in rows], cells, aovs), previews


def _buffer(rgb: np.ndarray) -> oiio.ImageBuf:
    buf = oiio.ImageBuf(oiio.ImageSpec(rgb.shape[1], rgb.shape[0], 3, "float"))
    buf.set_pixels(oiio.ROI(), np.ascontiguousarray(rgb, np.float32))
    return buf


def _write_sheet(path: Path, labels: list[str], cells: list[list[np.ndarray | None]],
                 aovs: list[str]) -> dict:
    shapes = [c.shape[:2] for row in cells for c in row if c is not None]
    cell_h = max((s[0] for s in shapes), default=LABEL)
    cell_w = max((s[1] for s in shapes), default=CELL_WIDTH)
    width = cell_w * len(aovs)
    height = LABEL + len(labels) * (LABEL + cell_h)
    sheet = np.empty((height, width, 3), np.float32)
    sheet[:] = BACKGROUND
    for j, row in enumerate(cells):
        top = LABEL + j * (LABEL + cell_h) + LABEL
        for i, cell in enumerate(row):
            if cell is not None:
                sheet[top:top + cell.shape[0], i * cell_w:i * cell_w + cell.shape[1]] = cell
    buf = _buffer(sheet)
    for i, aov in enumerate(aovs):
        oiio.ImageBufAlgo.render_text(buf, i * cell_w + 6, LABEL - 6, aov, FONT, "", (0.9, 0.9, 0.9))
    for j, label in enumerate(labels):
        y = LABEL + j * (LABEL + cell_h) + LABEL - 6
        oiio.ImageBufAlgo.render_text(buf, 6, y, label, FONT, "", (1.0, 0.85, 0.4))
    _write(buf, path)
    return {"cell": [cell_w, cell_h], "rows": len(labels), "columns": aovs, "label_height": LABEL}


def _write(buf: oiio.ImageBuf, path: Path) -> None:
    """8-bit PNG (the pictures are display-referred already), under the partial name every
    output gets first (a link planted there is removed, not followed)."""
    from usdrender.errors import InputError
    from usdrender.output.files import Staging

    with Staging(path.parent) as staging:
        temp = staging.temp_path(path.name)
        if not buf.write(str(temp), "uint8"):
            raise InputError(f"{path}: cannot write ({buf.geterror()}); nothing was written")
        staging.commit()
