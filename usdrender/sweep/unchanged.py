"""A sweep's files that come out the same as the variant before's: an AOV whose pass did not run
again (framegraph/reuse.py hands back the very pixel array it read for the variant before), written
with the same channels, precision, metadata and compression, is copied from the variant
before's folder instead of encoded again. The bytes are the same either way (files are
reproducible: output/images.py); encoding a 960x540 float EXR costs tens of milliseconds of
CPU that the next variant's passes would otherwise share the cores with."""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from usdrender.output.writer import PendingFile


@dataclass
class CopiedFile(PendingFile):
    """A PendingFile whose bytes are already on disk at ``source``; written by copying it when
    ``files`` says its folder was committed by this sweep (else encoded after all)."""

    source: Path | None = None
    files: UnchangedFiles | None = None

    def write(self, path: Path, compression: str) -> None:
        if not (self.files and self.files.copy(self.source, path)):
            super().write(path, compression)


def _same_metadata(a: dict, b: dict) -> bool:
    if a.keys() != b.keys():
        return False
    return all(np.array_equal(a[k], b[k]) if isinstance(a[k], np.ndarray) or isinstance(b[k], np.ndarray)
               else a[k] == b[k] for k in a)


class UnchangedFiles:
    """Remembers the files of the variant before. The sweep's writer thread writes variants in
    order and reports each folder it committed; a file is copied only from a folder committed
    by this sweep (not one a failed commit left as an earlier run had written it)."""

    def __init__(self):
        self._last: dict[str, tuple[PendingFile, Path, str]] = {}
        self._committed: set[Path] = set()
        self.copied = 0  # files copied (by the writer thread)

    def committed(self, folder: Path) -> None:
        """``folder``'s files are in place (the writer thread, in variant order)."""
        self._committed.add(folder)

    def copy(self, source: Path, target: Path) -> bool:
        """Copy ``source`` to ``target`` if its folder was committed here; whether it was."""
        if source.parent not in self._committed or not source.is_file():
            return False
        shutil.copyfile(source, target)
        self.copied += 1
        return True

    def substitute(self, files: list[PendingFile], folder: Path, compression: str) -> list[PendingFile]:
        out = []
        for f in files:
            before = self._last.get(f.name)
            if before is not None and before[0].pixels is f.pixels and before[2] == compression \
                    and before[0].channels == f.channels and before[0].precision == f.precision \
                    and _same_metadata(before[0].metadata, f.metadata):
                f = CopiedFile(f.name, f.pixels, f.channels, f.precision, f.metadata, f.record,
                               source=before[1] / f.name, files=self)
            out.append(f)
            self._last[f.name] = (f, folder, compression)
        return out
