"""Writers for one frame's AOVs into a staging folder: how each AOV is written (EXR or PNG,
precision, colour-space tag, SSAA filter) follows its AovSpec; RenderProducts become one
multi-channel file each."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from usdrender import __version__, log
from usdrender.frames import frame_suffix
from usdrender.output.files import Staging
from usdrender.output.images import write_exr, write_png
from usdrender.output.supersample import resolve


def ndc_matrix() -> np.ndarray:
    """Clip space to RenderMan/OIIO NDC: [0, 1] with (0, 0) at the top-left."""
    return np.array([[0.5, 0, 0, 0.5], [0, -0.5, 0, 0.5], [0, 0, 1, 0], [0, 0, 0, 1]])


def numbered(filename: str, suffix: str) -> str:
    """beauty.exr -> beauty.0001.exr for frame suffix .0001."""
    path = Path(filename)
    return str(path.with_name(f"{path.stem}{suffix}{path.suffix}"))


class AovWriter:
    """Writes one frame's AOVs into the staging folder and lists them; how each is written
    (EXR or PNG, precision, colour-space tag, SSAA filter) follows its AovSpec."""

    def __init__(self, staging: Staging, pipeline, colour, renderer: str, stage: str, ssaa: int = 1):
        self.staging, self.pipeline, self.colour = staging, pipeline, colour
        self.renderer, self.stage, self.ssaa = renderer, stage, ssaa

    def read(self, graph, name: str):
        spec = graph.aov_spec(name)
        return resolve(graph.read_aov(name), self.ssaa, spec.resolve_filter == "nearest")

    def metadata(self, graph, camera_path: str) -> dict:
        cam = graph.camera
        return {
            "worldtocamera": cam.view.T,
            "worldtoNDC": (ndc_matrix() @ cam.view_projection).T,
            "Software": f"usdrender {__version__}",
            "usdrender:stage": self.stage,
            "usdrender:camera": camera_path,
            "usdrender:renderer": self.renderer,
        }

    def write(self, graph, names: list[str], camera_path: str, suffix: str) -> list[dict]:
        metadata = self.metadata(graph, camera_path)
        output = self.pipeline.spec.output
        written = []
        for name in names:
            spec = graph.aov_spec(name)
            image = self.read(graph, name)
            filename = numbered(spec.filename, suffix)
            if spec.kind == "display":
                write_png(self.staging.temp_path(filename), image.pixels,
                          {"Software": f"usdrender {__version__}"})
            else:
                precision = "float" if spec.precision == "float" else output.exr_precision
                extra = {"oiio:ColorSpace": self.colour.working_space} if spec.kind == "colour" else {}
                write_exr(self.staging.temp_path(filename), image.pixels, image.channels, precision,
                          output.compression, {**metadata, **extra})
            written.append({"aov": name, "file": filename, "channels": list(image.channels)})
        return written

    def write_products(self, graph, products, camera_path: str, frame: float, padding: int,
                       numbered: bool) -> list[dict]:
        """One file per RenderProduct, its channels the product's ordered vars."""
        written = []
        for product in products:
            name = expand_frame_tokens(product.name, frame, padding, numbered)
            available = [v for v in product.vars if graph.aov_owner(v.aov) is not None]
            for var in product.vars:
                if var not in available:
                    log.warn(f"{product.path}: the pipeline writes no {var.aov!r} for RenderVar "
                             f"{var.name}; skipped")
            if not available:
                continue
            if Path(name).suffix.lower() in (".png", ".jpg", ".jpeg", ".tif", ".tiff"):
                aov = self.read(graph, "display")
                write_png(self.staging.temp_path(name), aov.pixels)
                written.append({"product": product.path, "file": name, "channels": ["R", "G", "B"]})
                continue
            pixels, channels = [], []
            for var in available:
                aov = self.read(graph, var.aov)
                prefix = var.name + "." if (channels and aov.channels[0] in ("R", "A")) else ""
                names = [prefix + c for c in aov.channels]
                if set(names) & set(channels):
                    names = [f"{var.name}.{c}" for c in aov.channels]
                pixels.append(aov.pixels)
                channels += names
            precision = "float" if any(v.precision == "float" for v in available) else "half"
            write_exr(self.staging.temp_path(name), np.concatenate(pixels, axis=-1), tuple(channels),
                      precision, self.pipeline.spec.output.compression,
                      self.metadata(graph, camera_path))
            written.append({"product": product.path, "file": name, "channels": channels})
        return written


def expand_frame_tokens(name: str, frame: float, padding: int, numbered: bool) -> str:
    """husk-style $F / $F4 and #### in product names; in a frame range (``numbered``) a name
    without a token gets the frame number before its extension."""
    out, n = re.subn(r"\$F(\d?)", lambda m: frame_suffix(frame, int(m.group(1) or 1)), name)
    out, k = re.subn(r"#+", lambda m: frame_suffix(frame, len(m.group(0))), out)
    if n or k or not numbered:
        return out
    path = Path(name)
    return str(path.with_name(f"{path.stem}.{frame_suffix(frame, padding)}{path.suffix}"))
