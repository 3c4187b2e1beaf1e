"""A sweep's unchanged files (usdrender/sweep/unchanged.py): a file whose pixels are the very
array the variant before wrote, with the same channels, precision, metadata and compression,
is copied from that variant's folder, byte for byte what encoding it gives; anything else is
encoded; and nothing is copied from a folder this sweep did not commit."""

from __future__ import annotations

import numpy as np
import pytest

from usdrender.output.writer import PendingFile
from usdrender.sweep.unchanged import CopiedFile, UnchangedFiles

META = {"worldtocamera": np.eye(4), "Software": "usdrender test"}


def _file(pixels, metadata=META, name="depth.exr") -> PendingFile:
    return PendingFile(name, pixels, ("Z",), "float", dict(metadata), {"file": name})


def _write(files, folder, compression="zip"):
    folder.mkdir(exist_ok=True)
    for f in files:
        f.write(folder / f.name, compression)


def test_the_same_array_is_copied_byte_for_byte(tmp_path):
    depth = np.random.default_rng(1).random((18, 32, 1)).astype(np.float32)
    unchanged = UnchangedFiles()
    first = unchanged.substitute([_file(depth)], tmp_path / "a", "zip")
    _write(first, tmp_path / "a")
    unchanged.committed(tmp_path / "a")
    second = unchanged.substitute([_file(depth)], tmp_path / "b", "zip")
    assert isinstance(second[0], CopiedFile)
    _write(second, tmp_path / "b")
    assert unchanged.copied == 1
    _write([_file(depth)], tmp_path / "encoded")
    assert (tmp_path / "b" / "depth.exr").read_bytes() == (tmp_path / "encoded" / "depth.exr").read_bytes()


DEPTH = np.zeros((18, 32, 1), np.float32)


@pytest.mark.parametrize("second, compression", [
    (_file(DEPTH.copy()), "zip"),  # equal values in another array: a pass that ran again
    (_file(DEPTH, {**META, "worldtocamera": np.diag([1.0, 1.0, 1.0, 2.0])}), "zip"),
    (_file(DEPTH), "piz"),
])
def test_other_pixels_metadata_or_compression_are_encoded(tmp_path, second, compression):
    unchanged = UnchangedFiles()
    _write(unchanged.substitute([_file(DEPTH)], tmp_path / "a", "zip"), tmp_path / "a")
    unchanged.committed(tmp_path / "a")
    assert not isinstance(unchanged.substitute([second], tmp_path / "b", compression)[0], CopiedFile)


def test_nothing_is_copied_from_a_folder_this_sweep_did_not_commit(tmp_path):
    """A commit that failed leaves the folder as an earlier run wrote it: encode instead."""
    depth = np.ones((18, 32, 1), np.float32)
    unchanged = UnchangedFiles()
    unchanged.substitute([_file(depth)], tmp_path / "a", "zip")  # its commit never happens
    _write([_file(np.zeros_like(depth))], tmp_path / "a")  # what an earlier run left there
    second = unchanged.substitute([_file(depth)], tmp_path / "b", "zip")
    _write(second, tmp_path / "b")
    _write([_file(depth)], tmp_path / "encoded")
    assert unchanged.copied == 0
    assert (tmp_path / "b" / "depth.exr").read_bytes() == (tmp_path / "encoded" / "depth.exr").read_bytes()
