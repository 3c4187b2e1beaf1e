"""Output folders that fight back: links planted where usdrender writes its lock and temporary
files, a folder another render holds, names the file system cannot take, a full disk or a
file-size limit, compare's --junit given a folder, and a frame range killed between summaries.
Each case is the bad input a user would give; each asserts the exit code, the one-line
message, and what is on disk afterwards, inside the output folder and outside it."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from helpers.stages import write_stage
from typer.testing import CliRunner

from usdrender.cli import app
from usdrender.output.files import HOST

pytestmark = pytest.mark.gl

RES = "16x16"
STAGE = '''
def Camera "Cam" {
    double3 xformOp:translate = (0, 0, 8)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Cube "Box" {
}
def DistantLight "Sun" {
}
'''


def _stage(folder: Path) -> Path:
    return write_stage(folder, STAGE)


def _snapshot(root: Path) -> dict[str, tuple[str, bytes | str]]:
    """Every entry under ``root``: links by their target, files by their bytes."""
    out: dict[str, tuple[str, bytes | str]] = {}
    for path in sorted(root.rglob("*")):
        name = str(path.relative_to(root))
        if path.is_symlink():
            out[name] = ("link", os.readlink(path))
        elif path.is_file():
            out[name] = ("file", path.read_bytes())
        else:
            out[name] = ("folder", "")
    return out


def _render(stage: Path, out: Path, *extra: str):
    return CliRunner().invoke(app, ["render", str(stage), "-o", str(out), "--res", RES,
                                    "-p", "forward", *extra])


def _error_lines(output: str) -> list[str]:
    return [line for line in output.splitlines() if line.strip() and not line.startswith("warning:")]


# 1. the lock file is never followed through a link

@pytest.mark.parametrize("target", ["file outside", "dangling"])
@pytest.mark.parametrize("frames", [["--frames", "1:2"]], ids=["range"])
def test_a_link_named_like_the_lock_is_refused_and_its_target_untouched(tmp_path, target, frames):
    stage = _stage(tmp_path)
    outside = tmp_path / "outside"
    outside.mkdir()
    victim = outside / "victim.txt"
    if target == "file outside":
        victim.write_bytes(b"precious bytes\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / ".usdrender.lock").symlink_to(victim)
    before = _snapshot(tmp_path)
    result = _render(stage, out, *frames)
    assert result.exit_code == 2, result.output
    assert _error_lines(result.output) == [
        f"error: {out}/.usdrender.lock: is a symbolic link, not usdrender's lock file; nothing was "
        "written (remove it to render into this folder)"]
    assert _snapshot(tmp_path) == before  # the target's bytes (or absence) and the link itself
    assert victim.exists() == (target == "file outside")


def test_links_planted_under_this_process_s_temporary_names_are_not_followed(tmp_path):
    """Temporary names hold the process id, so they can be guessed: a link planted under one
    is replaced by the render's own file, and its target, outside -o, is not written."""
    stage = _stage(tmp_path)
    outside = tmp_path / "outside"
    outside.mkdir()
    victim = outside / "victim.exr"
    victim.write_bytes(b"not an image")
    out = tmp_path / "out"
    out.mkdir()
    pid = os.getpid()  # CliRunner renders in this process
    (out / f".beauty.0001.partial-{pid}@{HOST}.exr").symlink_to(victim)
    (out / f".render.0001.partial-{pid}@{HOST}.json").symlink_to(victim)
    (out / f".render.partial-{pid}@{HOST}.json").symlink_to(outside / "summary.json")  # dangling
    result = _render(stage, out, "--frames", "1")
    assert result.exit_code == 0, result.output
    assert _snapshot(outside) == {"victim.exr": ("file", b"not an image")}
    assert not [p for p in out.iterdir() if p.is_symlink() or p.name.startswith(".")]
    assert (out / "beauty.0001.exr").stat().st_size > 100 and (out / "render.json").is_file()
