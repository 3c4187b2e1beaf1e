"""Writers for one frame's AOVs into a staging folder: how each AOV is written (EXR or PNG,
precision, colour-space tag, SSAA filter) follows its AovSpec; RenderProducts become one
multi-channel file each."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from usdrender import __version__, log
from usdrender.frames import expand_frame_tokens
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


@dataclass
class PendingFile:
    """One image read back from the GPU and waiting to be written (on any thread)."""

    name: str  # relative to the output folder
    pixels: np.ndarray
    channels: tuple[str, ...]
    precision: str  # half, float or uint8 (PNG)
    metadata: dict
    record: dict  # what the manifest lists for it

    def write(self, path: Path, compression: str) -> None:
        if self.precision == "uint8":
            write_png(path, self.pixels, self.metadata)
        else:
            write_exr(path, self.pixels, self.channels, self.precision, compression, self.metadata)


class AovWriter:
    """Reads one frame's AOVs back (on the GL thread) into PendingFiles, then writes them into
    a staging folder; how each is written (EXR or PNG, precision, colour-space tag, SSAA
    filter) follows its AovSpec."""

    def __init__(self, pipeline, colour, renderer: str, stage: str, ssaa: int = 1):
        self.pipeline, self.colour = pipeline, colour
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

    def png_metadata(self) -> dict:
        """The display image's tag follows the OCIO display (sRGB, Display P3, PQ, none for Raw)."""
        return {"Software": f"usdrender {__version__}", **self.colour.png_metadata()}

    def collect(self, graph, names: list[str], camera_path: str, suffix: str) -> list[PendingFile]:
        metadata = self.metadata(graph, camera_path)
        output = self.pipeline.spec.output
        files = []
        for name in names:
            spec = graph.aov_spec(name)
            image = self.read(graph, name)
            filename = numbered(spec.filename, suffix)
            record = {"aov": name, "file": filename, "channels": list(image.channels)}
            if spec.kind == "display":
                files.append(PendingFile(filename, image.pixels, image.channels, "uint8",
                                         self.png_metadata(), record))
                continue
            precision = "float" if spec.precision == "float" else output.exr_precision
            extra = {"oiio:ColorSpace": self.colour.working_space} if spec.kind == "colour" else {}
            files.append(PendingFile(filename, image.pixels, image.channels, precision,
                                     {**metadata, **extra}, record))
        return files

    def collect_products(self, graph, products, camera_path: str, frame: float, padding: int,
                         numbered: bool) -> list[PendingFile]:
        """One file per RenderProduct, its channels the product's ordered vars."""
        files = []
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
                files.append(PendingFile(name, aov.pixels, ("R", "G", "B"), "uint8", self.png_metadata(),
                                         {"product": product.path, "file": name,
                                          "channels": ["R", "G", "B"]}))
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
            files.append(PendingFile(name, np.concatenate(pixels, axis=-1), tuple(channels),
                                     precision, self.metadata(graph, camera_path),
                                     {"product": product.path, "file": name, "channels": channels}))
        return files

    def write(self, files: list[PendingFile], staging: Staging) -> list[dict]:
        compression = self.pipeline.spec.output.compression
        for f in files:
            f.write(staging.temp_path(f.name), compression)
        return [f.record for f in files]

