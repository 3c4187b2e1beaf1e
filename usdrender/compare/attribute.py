"""Which prims hold a failing image's differing pixels, from the renders' `primId` AOVs.

A render's IDs are its `primId` channel: the image's own file's (a multi-layer EXR), else the
`primId.exr` beside it (with the same frame number: `beauty.0012.exr` -> `primId.0012.exr`);
one uint32 channel, 0 where no prim is. The render.json beside it maps them to prim paths
(`"ids": {"primId": {"17": "/World/Chair"}}`; render.NNNN.json for a frame of a range).

A differing pixel (its error over the `fail` threshold) belongs to the prim under it in the
reference and to the one under it in the test: a prim that moved, appeared or vanished is
named, and where the two differ a pixel counts for both, so shares can add up to more than
100 %. A prim's share is its differing pixels over all differing pixels; pixels on no prim in
either render are "(no prim)"."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from usdrender.compare.load import Image, UnreadableError, load

ID_AOV = "primId"
NO_PRIM = "(no prim)"
LISTED = 10  # prims named in the JSON and the report; the rest are summed as "others"


def _frame(path: Path) -> str:
    """The frame part of a file name: beauty.0012.exr -> .0012, beauty.exr -> ''."""
    m = re.search(r"(\.-?\d+)$", path.stem)
    return m.group(1) if m else ""


def ids_of(image: Image) -> np.ndarray | None:
    """The render's prim IDs for ``image`` (H x W uint32), or None when it has none."""
    if ID_AOV in image.ints:
        return image.ints[ID_AOV]
    beside = image.path.with_name(f"{ID_AOV}{_frame(image.path)}.exr")
    if beside == image.path or not beside.is_file():
        return None
    try:
        ids = load(beside)
    except UnreadableError:
        return None
    values = ids.ints.get(ID_AOV)
    return values if values is not None and values.shape == image.pixels.shape[:2] else None


def paths_of(image: Image) -> dict[int, str]:
    """ID -> prim path from the render.json (or the frame's render.NNNN.json) beside it."""
    folder, frame = image.path.parent, _frame(image.path)
    for name in (f"render{frame}.json", "render.json") if frame else ("render.json",):
        try:
            table = json.loads((folder / name).read_text())["ids"][ID_AOV]
            return {int(k): str(v) for k, v in table.items()}
        except (OSError, ValueError, KeyError, TypeError):
            continue
    return {}


def attribute(result, failing: np.ndarray, files: tuple[Image, Image], keep_matte: bool
              ) -> tuple[list[dict] | None, np.ndarray | None]:
    """The prims of ``failing`` (H x W bool) with their shares, worst first, and (keep_matte)
    the worst prim's matte: 0 off it, 1 on it, 2 where it holds differing pixels."""
    ref_ids, test_ids = ids_of(files[0]), ids_of(files[1])
    total = int(failing.sum())
    if ref_ids is None or test_ids is None or total == 0 or ref_ids.shape != failing.shape \
            or test_ids.shape != failing.shape:
        return None, None
    under_ref, under_test = ref_ids[failing].astype(np.int64), test_ids[failing].astype(np.int64)
    # each differing pixel counts once per distinct prim under it (ref's and test's)
    both = np.concatenate([under_ref, under_test[under_test != under_ref]])
    ids, counts = np.unique(both, return_counts=True)
    order = np.lexsort((ids, ids == 0, -counts))  # most pixels first; a prim before "(no prim)"
    names = {**paths_of(files[1]), **paths_of(files[0])}
    prims = [{"id": int(ids[i]), "prim": NO_PRIM if ids[i] == 0 else names.get(int(ids[i]), f"id {ids[i]}"),
              "pixels": int(counts[i]), "share": float(counts[i]) / total} for i in order]
    listed, rest = prims[:LISTED], prims[LISTED:]
    if rest:
        listed.append({"id": None, "prim": f"{len(rest)} others", "pixels": sum(p["pixels"] for p in rest),
                       "share": sum(p["share"] for p in rest)})
    matte = None
    worst = next((p["id"] for p in prims if p["id"] != 0), None)
    if keep_matte and worst is not None:
        on = (ref_ids == worst) | (test_ids == worst)
        matte = on.astype(np.uint8) + (on & failing)
    return listed, matte


def describe(prims: list[dict] | None) -> str:
    """One clause for the verdict's message: where the differences are."""
    if not prims:
        return ""
    shown = ", ".join(f"{p['prim']} ({100 * p['share']:.0f} %)" for p in prims[:3])
    more = f" and {len(prims) - 3} more" if len(prims) > 3 else ""
    return f"differences on {shown}{more}"
