"""Frame ranges that survive a farm: frames committed one by one with their manifests, kill -9
at any moment, resume, progress lines, local workers and Dask workers giving the serial pixels,
the output-folder lock, failed frames, and USD's own diagnostics routed through our warnings."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers.once import made_once
from helpers.stages import small_lit_stage, square_camera, write_stage

from usdrender.batch.manifests import file_digest

pytestmark = pytest.mark.gl
STAGE: dict = {}  # the ranges' stage: small, the frames' bookkeeping is the point


@pytest.fixture(scope="module", autouse=True)
def _small_stage(tmp_path_factory):
    STAGE["path"] = small_lit_stage(tmp_path_factory.mktemp("stage"), glass=False)
RES = "48x27"


def _cli(*args, **kwargs):
    return subprocess.run([sys.executable, "-m", "usdrender", *args], capture_output=True,
                          text=True, timeout=600, **kwargs)


def _render(out, frames="1:3", *extra):
    return _cli("render", str(STAGE["path"]), "-o", str(out), "--res", RES, "--frames", frames,
                "-p", "deferred_basic", *extra)


def _complete_frames(folder: Path) -> dict[str, dict]:
    """Frame manifests whose files are all there with their sizes and digests."""
    out = {}
    for manifest in sorted(folder.glob("render.*.json")):
        record = json.loads(manifest.read_text())
        for f in record["files"]:
            path = folder / f["file"]
            assert path.stat().st_size == f["bytes"] and file_digest(path) == f["digest"], path
        out[manifest.name] = record
    return out


def _pixels(path: Path) -> np.ndarray:
    import OpenImageIO as oiio

    return oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT)


def test_each_frame_is_committed_with_its_manifest_and_the_summary_counts_them(tmp_path):
    out = tmp_path / "out"
    result = _render(out)
    assert result.returncode == 0, result.stderr
    frames = _complete_frames(out)
    assert sorted(frames) == ["render.0001.json", "render.0002.json", "render.0003.json"]
    assert {f["file"] for f in frames["render.0002.json"]["files"]} == {
        f"{n}.0002.exr" for n in ("depth", "normal", "albedo", "material", "position", "lighting",
                                  "beauty")} | {"beauty.0002.png"}
    summary = json.loads((out / "render.json").read_text())
    assert summary["frame_counts"] == {"requested": 3, "done": 3, "failed": 0, "skipped": 0}
    assert [f["status"] for f in summary["frames"]] == ["done"] * 3
    assert set(summary["digests"]) == {"stage", "pipeline", "settings"}
    assert summary["digests"]["pipeline"] == summary["pipeline"]["digest"]
    assert not list(out.glob(".*"))  # no partial or lock file left
    single = tmp_path / "single"
    assert _cli("render", str(STAGE["path"]), "-o", str(single), "--res", RES,
                "-p", "deferred_basic").returncode == 0
    assert not list(single.glob("render.*.json")) and (single / "render.json").is_file()


def test_kill_9_leaves_only_complete_frames_and_the_next_run_finishes_them(tmp_path):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "usdrender", "render", str(STAGE["path"]), "-o", str(out),
           "--res", RES, "--frames", "1:40", "-p", "deferred_basic"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 240
    while not (out / "render.0004.json").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = _complete_frames(out)
    assert 4 <= len(done) < 40
    numbers = {name.split(".")[1] for name in done}
    # the frame being committed when the kill came may have some files in place already (they
    # are moved one by one, its manifest last): it is not complete, and no other frame is there
    committing = f"{max(int(n) for n in numbers) + 1:0{len(next(iter(numbers)))}d}"
    for path in out.iterdir():
        if not path.name.startswith("."):
            assert path.name == "render.json" or path.name.split(".")[1] in numbers | {committing}, \
                path.name
    resumed = _cli(*cmd[3:], "--resume", "--progress", "json")
    assert resumed.returncode == 0, resumed.stderr
    events = [json.loads(line) for line in resumed.stderr.splitlines() if line.startswith("{")]
    assert sum(e.get("status") == "skipped" for e in events) == len(done)
    assert len(_complete_frames(out)) == 40
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no stray temporary files
    summary = json.loads((out / "render.json").read_text())
    counts = summary["frame_counts"]
    assert counts["skipped"] == len(done) and counts["done"] == 40 - len(done)


def test_resume_rerenders_what_does_not_match_and_refuses_other_settings(tmp_path):
    out = tmp_path / "out"
    assert _render(out).returncode == 0
    before = (out / "beauty.0001.exr").stat().st_mtime_ns
    damaged = out / "depth.0002.exr"
    damaged.write_bytes(damaged.read_bytes()[:100])
    again = _render(out, "1:3", "--resume", "--progress", "json")
    assert again.returncode == 0, again.stderr
    statuses = {e["frame"]: e["status"] for e in map(json.loads, again.stderr.splitlines()[:-1])
                if e.get("event") == "frame"}
    assert statuses == {1.0: "skipped", 2.0: "done", 3.0: "skipped"}
    assert (out / "beauty.0001.exr").stat().st_mtime_ns == before
    assert len(_complete_frames(out)) == 3
    other = _render(out, "1:3", "--resume", "--set", "tonemap.exposure=1")
    lines = [x for x in other.stderr.splitlines() if x.strip()]
    assert other.returncode == 2 and len(lines) == 1 and "the pipeline differs" in lines[0]
    assert _render(out, "1:3", "--resume", "--force", "--set", "tonemap.exposure=1").returncode == 0


def test_progress_as_farms_read_it(tmp_path):
    alf = _render(tmp_path / "a", "1:4", "--progress", "alf")
    percents = [int(x.split()[1].rstrip("%")) for x in alf.stderr.splitlines()
                if x.startswith("ALF_PROGRESS")]
    assert percents == sorted(percents) and percents[-1] == 100 and len(percents) == 5
    quiet = _render(tmp_path / "q", "1:2", "-q", "--log-file", str(tmp_path / "log.txt"))
    assert quiet.returncode == 0 and quiet.stderr == "" and quiet.stdout == ""
    log = (tmp_path / "log.txt").read_text()
    assert "info: wrote" in log and "frame(s)" in log


@pytest.fixture(scope="module")
def serial_frames(tmp_path_factory) -> Path:
    """Frames 1 to 8 rendered serially, once per run: the pixels workers and Dask must give."""
    def make(folder):
        result = _render(folder, "1:8")
        assert result.returncode == 0, result.stderr

    return made_once(tmp_path_factory, "batch_serial_frames", make)


def test_local_workers_give_the_serial_pixels(tmp_path, serial_frames):
    parallel = tmp_path / "parallel"
    result = _render(parallel, "1:4", "--workers", "2")
    assert result.returncode == 0, result.stderr
    files = sorted(p.name for p in parallel.glob("*.exr")) + sorted(p.name for p in parallel.glob("*.png"))
    assert len(files) == 32
    for name in files:
        np.testing.assert_array_equal(_pixels(parallel / name), _pixels(serial_frames / name),
                                      err_msg=name)
    assert len(_complete_frames(parallel)) == 4


def test_a_second_run_into_the_same_folder_is_refused(tmp_path):
    from usdrender.batch.lock import FolderLock

    out = tmp_path / "out"
    with FolderLock(out):
        result = _render(out)
    lines = [x for x in result.stderr.splitlines() if x.strip()]
    assert result.returncode == 2 and len(lines) == 1
    assert f"another render is writing this folder (process {os.getpid()}" in lines[0]
    assert not list(out.glob("*.exr"))


@pytest.mark.parametrize("args, message", [
    (["--workers", "0"], "--workers 0: expected 1 to 256 worker processes"),
    (["--scheduler", "not an address"], "--scheduler not an address: expected a Dask scheduler address"),
    (["--scheduler", "tcp://127.0.0.1:9"], "--scheduler tcp://127.0.0.1:9: cannot reach the scheduler"),
    (["--progress", "loud"], "--progress loud: expected one of auto, bar, json, alf, none"),
])
def test_bad_batch_options_are_one_line_and_exit_2(tmp_path, args, message):
    result = _render(tmp_path / "out", "1:2", *args)
    lines = [x for x in result.stderr.splitlines() if x.strip()]
    assert result.returncode == 2 and len(lines) == 1 and message in lines[0], result.stderr
    assert not list((tmp_path / "out").glob("*.exr")) if (tmp_path / "out").exists() else True


def test_usd_diagnostics_go_through_our_warnings(tmp_path):
    stage = write_stage(tmp_path, 'def Xform "A" (\n    prepend references = @./nope.usda@\n)\n{\n}\n'
                                  'def Sphere "S" {\n}\n')
    result = _cli("render", str(stage), "-o", str(tmp_path / "out"), "--res", "16x16")
    assert result.returncode == 0
    assert "Warning: in" not in result.stderr  # USD's raw line is not on the terminal
    warnings = json.loads((tmp_path / "out" / "render.json").read_text())["warnings"]
    assert sum("nope.usda" in w for w in warnings) == 1


def test_usd_diagnostic_text_is_parsed_into_warnings():
    from usdrender import log
    from usdrender.usd_diagnostics import messages, report

    text = ("Warning: in _Fn at line 12 of /x/stage.cpp -- In </A>: Something odd happened "
            "(instantiating stage on stage @/s.usda@ <0x1>)\n"
            "Coding Error: in Do at line 3 of f.cpp -- a bug\n  continued here\n")
    assert messages(text) == [("Warning", "In </A>: Something odd happened"),
                              ("Coding Error", "a bug continued here")]
    log.begin_render()
    report(text)
    assert log.take_warnings() == ["USD warning: In </A>: Something odd happened",
                                   "USD coding error: a bug continued here"]


def test_dask_workers_render_every_frame_even_when_one_dies(tmp_path, dask_cluster, serial_frames):
    cluster = dask_cluster
    from distributed import Client

    serial, out = serial_frames, tmp_path / "dask"
    cmd = [sys.executable, "-m", "usdrender", "render", str(STAGE["path"]), "-o", str(out), "--res",
           RES, "--frames", "1:8", "-p", "deferred_basic", "--scheduler", cluster.scheduler_address]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    with Client(cluster) as client:
        deadline = time.monotonic() + 240
        while not (out / "render.0002.json").exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        pids = client.run(os.getpid)
        os.kill(next(iter(pids.values())), signal.SIGKILL)  # one worker dies mid-run
    _, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 0, stderr
    assert len(_complete_frames(out)) == 8
    for name in sorted(p.name for p in serial.glob("*.exr")):
        np.testing.assert_array_equal(_pixels(out / name), _pixels(serial / name), err_msg=name)


def test_static_meshes_are_read_once_per_range_and_animated_ones_every_frame(tmp_path, render_to):
    """Only meshes whose attributes might vary in time are read again (scene/mesh_cache.py):
    a static set, a mesh that only moves and a static cube are reused from the second frame on;
    a deforming mesh, one whose colour is animated and a sphere whose radius is are not; every
    frame equals a render of that time alone."""
    def quad(name, body):
        return f'''
def Mesh "{name}" {{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    uniform token subdivisionScheme = "none"
    {body}
}}'''
    static_set = quad("Set", '''point3f[] points = [(-3, -2, -1), (3, -2, -1), (3, -1, -1), (-3, -1, -1)]
    color3f[] primvars:displayColor = [(0.8, 0.8, 0.8)]''')
    deforming = quad("Flag", '''point3f[] points.timeSamples = {
        1: [(-1, 0, 0), (0, 0, 0), (0, 1, 0), (-1, 1, 0)],
        3: [(-1, 0, 0), (1, 0, 0), (1, 2, 0), (-1, 2, 0)],
    }
    color3f[] primvars:displayColor = [(0.2, 0.4, 0.9)]''')
    tinted = quad("Tint", '''point3f[] points = [(1, -1, 0), (2, -1, 0), (2, 0, 0), (1, 0, 0)]
    color3f[] primvars:displayColor.timeSamples = { 1: [(1, 0, 0)], 3: [(0, 1, 0)] }''')
    moving = quad("Slide", '''point3f[] points = [(0, 0, 0), (0.5, 0, 0), (0.5, 0.5, 0), (0, 0.5, 0)]
    double3 xformOp:translate.timeSamples = { 1: (-2.5, 1, 0), 3: (-1.5, 1.5, 0) }
    uniform token[] xformOpOrder = ["xformOp:translate"]''')
    implicit = '''
def Cube "Box" {
    double size = 0.5
    double3 xformOp:translate = (2, 1.2, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Sphere "Pulse" {
    double radius.timeSamples = { 1: 0.2, 3: 0.6 }
    double3 xformOp:translate = (0.5, -1.4, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}'''
    body = '''
def Camera "Cam" {
    double3 xformOp:translate = (0, 0, 8)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def DistantLight "Sun" {
    float inputs:intensity = 2
}
''' + static_set + deforming + tinted + moving + implicit
    stage = write_stage(tmp_path, body)
    out, manifest = render_to(stage, frames="1:3", resolution="48x32", pipeline="deferred_basic")
    reused = [json.loads((out / f"render.000{n}.json").read_text())["static_meshes_reused"]
              for n in (1, 2, 3)]
    assert reused == [0, 3, 3]  # Set, Slide, Box
    for n in (1, 2, 3):
        alone, _ = render_to(stage, time=float(n), resolution="48x32", pipeline="deferred_basic")
        assert np.array_equal(_pixels(out / f"beauty.000{n}.exr"), _pixels(alone / "beauty.exr")), n
    assert not np.array_equal(_pixels(out / "beauty.0001.exr"), _pixels(out / "beauty.0002.exr"))


# frame 2 only: held past its sample, the NaN would be frame 3's as well, and a second worker
# could name frame 3 first
NAN_AT_FRAME_2 = '''
def Cube "Box" {
}
def Mesh "Tri" {
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points.timeSamples = {
        1: [(0, 0, 0), (1, 0, 0), (0, 1, 0)],
        2: [(0, 0, 0), (nan, 0, 0), (0, 1, 0)],
        3: [(0, 0, 0), (1, 0, 0), (0, 1, 0)],
    }
}
'''


@pytest.mark.parametrize("workers", ["1", "2"])
def test_strict_stops_a_range_at_the_frame_with_the_problem(tmp_path, workers):
    # a camera: a camera-less range is framed by its bounds over every frame, read up front
    stage = write_stage(tmp_path, square_camera("(0, 0, 10)") + NAN_AT_FRAME_2)
    args = ["render", str(stage), "--res", "16x16", "--frames", "1:3", "-p", "forward",
            "--workers", workers]
    assert _cli(*args, "-o", str(tmp_path / "lax")).returncode == 0  # a warning, every frame
    out = tmp_path / "out"
    result = _cli(*args, "-o", str(out), "--strict")
    # exit 2 as for a single frame (a failed frame of a range would be 5), the frame named
    assert result.returncode == 2, result.stderr
    assert "frame 2" in result.stderr and "--strict" in result.stderr and "/Tri" in result.stderr
    assert "Traceback" not in result.stderr
    # the frames committed before it are kept and listed; the frame with the problem is not
    summary = out / "render.json"  # none when the workers stopped before a frame committed
    frames = json.loads(summary.read_text())["frames"] if workers == "1" or summary.exists() else []
    statuses = {f["frame"]: f["status"] for f in frames}
    assert set(statuses.values()) <= {"done"} and 2.0 not in statuses, statuses
    if workers == "1":  # with workers, frame 1 may still be rendering when frame 2 stops them
        assert statuses == {1.0: "done"}, statuses


@pytest.mark.parametrize("workers", ["1", "2"])
def test_fail_fast_stops_at_the_failed_frame_and_reports_it_once(tmp_path, workers):
    """Frame 2's camera cannot be projected: --fail-fast stops the range with exit 2, and the
    failed frame is one progress event, one record and one count (a worker's failure was taken
    a second time while the workers stopped)."""
    stage = tmp_path / "s.usda"
    stage.write_text("""#usda 1.0
(
    startTimeCode = 1
    endTimeCode = 4
)
def Camera "cam"
{
    float focalLength.timeSamples = { 1: 50, 2: 1e-38, 3: 50, 4: 50 }
    double3 xformOp:translate = (0, 0, 10)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Sphere "s" {}
""")
    out = tmp_path / "out"
    result = _cli("render", str(stage), "-o", str(out), "--res", "16x16", "-p", "forward",
                  "--frames", "1:4", "--workers", workers, "--fail-fast", "--progress", "json")
    assert result.returncode == 2, result.stderr
    assert result.stderr.splitlines()[-1].startswith("error: frame 2: /cam.focalLength: 1e-38")
    events = [json.loads(line) for line in result.stderr.splitlines() if line.startswith("{")]
    failed = [e["frame"] for e in events if e["event"] == "frame" and e["status"] == "failed"]
    assert failed == [2.0]
    finish = next(e for e in events if e["event"] == "finish")
    summary = json.loads((out / "render.json").read_text())
    assert finish["failed"] == summary["frame_counts"]["failed"] == 1
    assert [f["frame"] for f in summary["frames"] if f["status"] == "failed"] == [2.0]


def test_resume_without_a_summary_refuses_frames_rendered_with_other_settings(tmp_path):
    """A range killed before its first render.json leaves only frame manifests: each carries
    the digests it was rendered with, so --resume still refuses another pipeline instead of
    keeping those frames."""
    out = tmp_path / "out"
    assert _render(out, "1:2").returncode == 0
    (out / "render.json").unlink()
    manifest = json.loads((out / "render.0001.json").read_text())
    assert set(manifest["digests"]) == {"stage", "pipeline", "settings"}
    other = _render(out, "1:2", "--resume", "--set", "tonemap.exposure=1")
    lines = [x for x in other.stderr.splitlines() if x.strip()]
    assert other.returncode == 2 and len(lines) == 1, other.stderr
    assert "the pipeline differs" in lines[0] and "(render.0001.json)" in lines[0]
    same = _render(out, "1:2", "--resume", "--progress", "json")
    assert same.returncode == 0, same.stderr
    summary = json.loads((out / "render.json").read_text())
    assert summary["frame_counts"]["skipped"] == 2
    assert all("digests" not in f for f in summary["frames"])  # held once, at the top
