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

from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from usdrender.compare.load import load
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


def _ranges(folders: list[Path], aovs: list[str]) -> dict[str, tuple[float, float]]:
    out = {}
    for aov in aovs:
        lo, hi = np.inf, -np.inf
        for folder in folders:
            path = aov_file(folder, aov)
            if path is None or path.suffix == ".png":
                continue
            values = load(path).pixels[..., :3]
            finite = values[np.isfinite(values)]
            if finite.size:
                lo, hi = min(lo, float(finite.min())), max(hi, float(finite.max()))
        out[aov] = (lo, hi) if lo < hi else (0.0, 1.0)
    return out


def picture(path: Path, views: Views, data_range: tuple[float, float]) -> np.ndarray:
    image = load(path)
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
    buf = oiio.ImageBuf(oiio.ImageSpec(w, h, 3, "float"))
    buf.set_pixels(oiio.ROI(), np.ascontiguousarray(rgb, np.float32))
    roi = oiio.ROI(0, width, 0, max(1, round(h * width / w)), 0, 1, 0, 3)
    return oiio.ImageBufAlgo.resample(buf, roi=roi).get_pixels(oiio.FLOAT)


def write_contact_sheet(path: Path, rows: list[tuple[str, Path]], aovs: list[str]) -> dict:
    """``rows``: (label, variant folder). Returns the layout: cell size, rows, columns."""
    folders = [folder for _, folder in rows]
    ranges = _ranges(folders, aovs)
    views = Views(colour_of(*folders))
    cells: list[list[np.ndarray | None]] = []
    for folder in folders:
        cells.append([None if (p := aov_file(folder, aov)) is None else
                      _cell(picture(p, views, ranges[aov]), CELL_WIDTH) for aov in aovs])
    shapes = [c.shape[:2] for row in cells for c in row if c is not None]
    cell_h = max((s[0] for s in shapes), default=LABEL)
    cell_w = max((s[1] for s in shapes), default=CELL_WIDTH)
    width = cell_w * len(aovs)
    height = LABEL + len(rows) * (LABEL + cell_h)
    sheet = np.empty((height, width, 3), np.float32)
    sheet[:] = BACKGROUND
    for j, row in enumerate(cells):
        top = LABEL + j * (LABEL + cell_h) + LABEL
        for i, cell in enumerate(row):
            if cell is not None:
                sheet[top:top + cell.shape[0], i * cell_w:i * cell_w + cell.shape[1]] = cell
    buf = oiio.ImageBuf(oiio.ImageSpec(width, height, 3, "float"))
    buf.set_pixels(oiio.ROI(), sheet)
    for i, aov in enumerate(aovs):
        oiio.ImageBufAlgo.render_text(buf, i * cell_w + 6, LABEL - 6, aov, FONT, "", (0.9, 0.9, 0.9))
    for j, (label, _) in enumerate(rows):
        y = LABEL + j * (LABEL + cell_h) + LABEL - 6
        oiio.ImageBufAlgo.render_text(buf, 6, y, label, FONT, "", (1.0, 0.85, 0.4))
    _write(buf, path)
    return {"cell": [cell_w, cell_h], "rows": len(rows), "columns": aovs, "label_height": LABEL}


def _write(buf: oiio.ImageBuf, path: Path) -> None:
    """8-bit PNG (the pictures are display-referred already), under a temporary name first."""
    path.parent.mkdir(parents=True, exist_ok=True)
    temp = path.with_name(f".{path.stem}.partial{path.suffix}")
    if not buf.write(str(temp), "uint8"):
        raise OSError(f"{path}: cannot write ({buf.geterror()})")
    temp.replace(path)


def write_previews(folder: Path, rows: list[tuple[str, Path]], aovs: list[str]) -> dict:
    """Full-size PNG pictures of every (variant, AOV) for the HTML index, as the sheet shows
    them; returns {variant folder name: {aov: path relative to ``folder``}}."""
    folders = [f for _, f in rows]
    ranges = _ranges(folders, aovs)
    views = Views(colour_of(*folders))
    out: dict = {}
    for variant in folders:
        out[variant.name] = {}
        for aov in aovs:
            source = aov_file(variant, aov)
            if source is None:
                continue
            rgb = picture(source, views, ranges[aov])
            buf = oiio.ImageBuf(oiio.ImageSpec(rgb.shape[1], rgb.shape[0], 3, "float"))
            buf.set_pixels(oiio.ROI(), np.ascontiguousarray(rgb))
            target = folder / "previews" / variant.name / f"{aov}.png"
            _write(buf, target)
            out[variant.name][aov] = str(target.relative_to(folder))
    return out
