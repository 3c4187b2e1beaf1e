"""A multi-layer EXR compared layer by layer: each layer is an image of its own (its kind,
thresholds, FLIP and verdict), named FILE/LAYER, so `beauty*` or `depth*` thresholds apply to
a layer as they do to a file of its own.

The layers are the ones the render.json beside the file lists for it (usdrender's
``--aov-file single`` and RenderProducts), named by AOV: ``render.exr/depth``. Without one
they are Nuke's: a channel ``albedo.R`` is in layer ``albedo``, ``N.x`` in ``N``, and every
bare channel (``R G B A``, ``Z``, ``roughness``) in the file's main layer, ``rgba``; a file of
one layer (``normal.exr``, ``material.exr``) is compared whole."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

from usdrender.compare.load import COLOUR_CHANNELS, Image


def groups(channels: tuple[str, ...]) -> dict[str, tuple[str, ...]]:
    """Nuke's layers of ``channels``: by the prefix before the last dot; bare ones in rgba."""
    out: dict[str, list[str]] = {}
    for c in channels:
        out.setdefault(c.rsplit(".", 1)[0] if "." in c else "rgba", []).append(c)
    return {k: tuple(v) for k, v in out.items()}


def listed_layers(path: Path, channels: tuple[str, ...]) -> dict[str, tuple[str, ...]] | None:
    """The file's layers (AOV -> channels) from the render.json beside it, if it lists them
    and they are the file's channels."""
    try:
        manifest = json.loads((path.parent / "render.json").read_text())
        record = next(f for f in manifest["files"] if Path(f["file"]).name == path.name and "layers" in f)
        layers = {str(aov): tuple(names) for aov, names in record["layers"].items()}
    except (OSError, ValueError, KeyError, TypeError, StopIteration):
        return None
    listed = [c for names in layers.values() for c in names]
    return layers if sorted(listed) == sorted(channels) else None


def split(image: Image) -> dict[str, Image]:
    """Layer name -> its image; {"": image} for a file of one layer."""
    found = listed_layers(image.path, image.channels) or groups(image.channels)
    if len(found) <= 1:
        return {"": image}
    parts = {}
    for name, channels in found.items():
        short = tuple(c.rsplit(".", 1)[-1] for c in channels)
        # a colour layer's channels lose their prefix (albedo.R -> R), so it is judged as colour
        own = short if all(c in short for c in COLOUR_CHANNELS) else channels
        kind = "colour" if all(c in own for c in COLOUR_CHANNELS) else "data"
        parts[name] = replace(image, pixels=image.take(channels), channels=own, kind=kind,
                              ints={o: image.ints[c] for c, o in zip(channels, own, strict=True)
                                    if c in image.ints})
    return parts
