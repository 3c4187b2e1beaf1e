"""Output folders that fight back: links planted where usdrender writes its lock and temporary
files, a folder another render holds, names the file system cannot take, a full disk or a
file-size limit, compare's --junit given a folder, and a frame range killed between summaries.
Each case is the bad input a user would give; each asserts the exit code, the one-line
message, and what is on disk afterwards, inside the output folder and outside it."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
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


def _start_and_pause(out: Path, *args: str) -> subprocess.Popen:
    """``usdrender ARGS -o OUT`` in a process of its own, stopped (SIGSTOP) as soon as it holds
    OUT's lock: a render caught in the middle, for as long as the test needs."""
    proc = subprocess.Popen([sys.executable, "-m", "usdrender", *args, "-o", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while True:
        try:
            if json.loads((out / ".usdrender.lock").read_text()).get("pid") == proc.pid:
                break
        except (OSError, ValueError):
            pass
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"the render never held its lock: {proc.communicate()}")
        time.sleep(0.005)
    proc.send_signal(signal.SIGSTOP)
    return proc


def _resume(proc: subprocess.Popen) -> tuple[int, str]:
    proc.send_signal(signal.SIGCONT)
    _, stderr = proc.communicate(timeout=300)
    return proc.returncode, stderr


def _holder(proc: subprocess.Popen) -> str:
    return f"another render is writing this folder (process {proc.pid} on {socket.gethostname()}, since "


# 1. the lock file is never followed through a link

@pytest.mark.parametrize("target", ["file outside", "dangling"])
@pytest.mark.parametrize("frames", [["--frames", "1:2"], []], ids=["range", "single"])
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


# 2. every render holds its folder's lock

@pytest.fixture
def paused():
    """Renders started by _start_and_pause, let go (and reaped) however the test ends."""
    procs: list[subprocess.Popen] = []
    yield procs
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(signal.SIGCONT)
            proc.kill()
            proc.communicate()


def test_a_single_frame_beside_a_frame_range_is_refused(tmp_path, paused):
    stage, out = _stage(tmp_path), tmp_path / "out"
    paused.append(_start_and_pause(out, "render", str(stage), "--res", RES, "-p", "forward",
                                   "--frames", "1:20"))
    result = _render(stage, out)
    assert result.exit_code == 2, result.output
    lines = _error_lines(result.output)
    assert len(lines) == 1 and lines[0].startswith(f"error: {out}: {_holder(paused[0])}"), lines
    code, stderr = _resume(paused[0])
    assert code == 0, stderr
    summary = json.loads((out / "render.json").read_text())  # the range's, not overwritten
    assert summary["frame_counts"] == {"requested": 20, "done": 20, "failed": 0, "skipped": 0}
    assert not (out / "beauty.exr").exists() and not list(out.glob(".*"))


def test_two_single_frames_into_one_folder_the_second_is_refused(tmp_path, paused):
    stage, out = _stage(tmp_path), tmp_path / "out"
    paused.append(_start_and_pause(out, "render", str(stage), "--res", RES, "-p", "forward"))
    result = _render(stage, out, "--res", "32x18")
    assert result.exit_code == 2, result.output
    lines = _error_lines(result.output)
    assert len(lines) == 1 and lines[0].startswith(f"error: {out}: {_holder(paused[0])}"), lines
    code, stderr = _resume(paused[0])
    assert code == 0, stderr
    assert json.loads((out / "render.json").read_text())["resolution"] == [16, 16]  # the first's
    assert not list(out.glob(".*"))


def test_a_sweep_holds_its_folder_and_locks_each_variant_folder_it_writes(tmp_path, paused):
    """A sweep holds its own folder's lock throughout; each variant's files move into its
    folder under that folder's lock, so a render writing there at the time makes the sweep
    stop (exit 2, naming it) instead of mixing the two renders' files."""
    stage, out = _stage(tmp_path), tmp_path / "sweep"
    taken = out / "tonemap.exposure=1"
    paused.append(_start_and_pause(taken, "render", str(stage), "--res", RES, "-p", "forward"))
    result = CliRunner().invoke(app, ["sweep", str(stage), "-o", str(out), "--res", "32x18", "-p",
                                      "forward", "--vary", "tonemap.exposure=0,1", "--score", "none"])
    assert result.exit_code == 2, result.output
    lines = _error_lines(result.output)
    assert len(lines) == 1 and lines[0].startswith(f"error: {taken}: {_holder(paused[0])}"), lines
    assert [p.name for p in taken.iterdir()] == [".usdrender.lock"]  # nothing of the sweep's
    code, stderr = _resume(paused[0])
    assert code == 0, stderr
    assert json.loads((taken / "render.json").read_text())["resolution"] == [16, 16]
    assert not (out / "sweep.json").exists() and not list(out.glob(".*"))


# 3. names longer than the file system takes are refused before anything renders

def _product_stage(folder: Path, product_name: str) -> Path:
    """The stage with RenderSettings whose one RenderProduct (the beauty) is ``product_name``."""
    path = write_stage(folder, STAGE + f'''
def Scope "Render" {{
    def RenderSettings "Main" {{
        rel products = </Render/Main/Beauty>
        def RenderProduct "Beauty" {{
            token productName = "{product_name}"
            rel orderedVars = </Render/Vars/color>
        }}
    }}
    def Scope "Vars" {{
        def RenderVar "color" {{
            string sourceName = "Ci"
        }}
    }}
}}
''')
    path.write_text(path.read_text().replace(
        "metersPerUnit = 1\n", 'metersPerUnit = 1\n    renderSettingsPrimPath = "/Render/Main"\n'))
    return path


@pytest.mark.parametrize("product, frames, message", [
    ("a" * 300 + ".exr", [], "its file name is 304 bytes; the file system takes names of up to {max} "
                             "bytes, less {overhead} for the temporary name it is first written under"),
    # fits NAME_MAX, but not the temporary name ".NAME.partial-PID@HOST.EXT" written first
    ("b" * 246 + ".exr", [], "its file name is 250 bytes; the file system takes names of up to "
                             "{max} bytes, less"),
    ("c" * 300 + "/beauty.exr", [], "the folder name cccccccccccccccccccc... is 300 bytes; the file "
                                    "system takes names of up to {max} bytes"),
    ("d" * 300 + ".$F4.exr", ["--frames", "1:2"], "at frame 1 'dddddddddd"),
])
def test_a_product_name_too_long_for_the_file_system_is_refused_before_rendering(
        tmp_path, product, frames, message):
    from usdrender.output.paths import _temporary_overhead

    stage = _product_stage(tmp_path, product)
    before = _snapshot(tmp_path)
    result = _render(stage, tmp_path / "out", *frames)
    assert result.exit_code == 2, result.output
    lines = _error_lines(result.output)
    expected = message.format(max=os.pathconf(tmp_path, "PC_NAME_MAX"), overhead=_temporary_overhead())
    assert len(lines) == 1 and lines[0].startswith("error: /Render/Main/Beauty.productName"), lines
    assert expected in lines[0] and "Traceback" not in result.output
    assert _snapshot(tmp_path) == before  # nothing written, -o not even made


def test_an_output_folder_name_too_long_is_exit_2(tmp_path):
    out = tmp_path / ("o" * 300)
    stage = _stage(tmp_path)
    result = _render(stage, out)
    assert result.exit_code == 2, result.output
    assert _error_lines(result.output) == [f"error: {out}: cannot be the output folder (File name too long)"]
    assert list(tmp_path.iterdir()) == [stage]
