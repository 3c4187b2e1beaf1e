"""The layers a stage composes, checked before USD reads them: USD opens a sublayer, reference
or payload that is a FIFO or a device and waits on it for ever, beyond the reach of signals."""

from __future__ import annotations

import os

from pxr import Sdf, UsdUtils

from usdrender.errors import InputError
from usdrender.scene.texture_files import not_regular

MAX_LAYERS = 100_000  # a stage of more layers is refused rather than walked for minutes


def _is_layer(path: str) -> bool:
    return Sdf.FileFormat.FindByExtension(os.path.splitext(path)[1].lstrip(".")) is not None


def check_layer_files(path: str, load_payloads: bool = True) -> list[Sdf.Layer]:
    """Open the layer at ``path`` and every layer it reaches through sublayers, references and
    (when loaded) payloads, refusing one that is no regular file (exit 2 naming the layer that
    points at it). The layers are returned open, so USD reuses them instead of reading them
    again; a layer that is missing or broken is left to USD's own composition errors."""
    try:
        root = Sdf.Layer.FindOrOpen(path)
    except Exception:  # noqa: BLE001 - a broken stage: opening it says why
        return []
    if root is None:
        return []
    layers, todo, seen = [root], [root], {root.realPath}
    while todo:
        layer = todo.pop()
        sublayers, references, payloads = UsdUtils.ExtractExternalReferences(layer.identifier)
        arcs = [("sublayer", a) for a in sublayers] + [("reference", a) for a in references]
        arcs += [("payload", a) for a in payloads]
        for arc, asset in arcs:
            if not asset or "[" in asset or not _is_layer(asset):
                continue  # a package's own entry, or a texture or MaterialX file
            target = layer.ComputeAbsolutePath(asset)
            if not target or target in seen or not os.path.lexists(target):
                continue
            problem = not_regular(target)
            if problem:
                raise InputError(f"{layer.realPath or layer.identifier}: {arc} @{asset}@ is "
                                 f"{problem}")
            if arc == "payload" and not load_payloads:
                continue
            seen.add(target)
            if len(seen) > MAX_LAYERS:
                raise InputError(f"{path}: the stage reaches more than {MAX_LAYERS} layers")
            try:
                opened = Sdf.Layer.FindOrOpen(target)
            except Exception:  # noqa: BLE001 - a broken layer: USD reports it when composing
                continue
            if opened is not None:
                layers.append(opened)
                todo.append(opened)
    return layers
