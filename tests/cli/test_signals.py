"""SIGTERM, SIGHUP and SIGINT stop a render after the current write, leave no partial file, say
in one line what was complete and exit 128 + the signal number; a later run removes what a
kill -9 left and names it."""

import json
import signal
import subprocess
import sys
import time

import pytest
from helpers.stages import DEFAULT_SCENE

pytestmark = pytest.mark.gl


def _start(out):
    """A long frame range (each frame writes several files), started in the background."""
    return subprocess.Popen([sys.executable, "-m", "usdrender", "render", str(DEFAULT_SCENE), "-o",
                             str(out), "--res", "64x36", "--frames", "1:400", "-p", "deferred_basic"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _partials(out):
    return [p for p in out.rglob("*") if ".partial-" in p.name] if out.exists() else []


def _wait_for_partials(proc, out):
    deadline = time.monotonic() + 90
    while not _partials(out):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the render wrote nothing"
        time.sleep(0.02)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT],
                         ids=["SIGTERM", "SIGHUP", "SIGINT"])
def test_signal_stops_cleanly(tmp_path, signum):
    out = tmp_path / "out"
    proc = _start(out)
    _wait_for_partials(proc, out)
    proc.send_signal(signum)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signum, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    assert lines[0].startswith(f"interrupted: {signal.Signals(signum).name} after ")
    assert "of 400 frame(s) were rendered; each frame render.json lists as done is complete" in lines[0]
    assert "Traceback" not in stderr
    assert _partials(out) == []
    # frames commit one by one: what is on disk is exactly the frames render.json calls done
    summary = json.loads((out / "render.json").read_text()) if (out / "render.json").exists() else {}
    done = [f for f in summary.get("frames", []) if f["status"] == "done"]
    listed = {f["file"] for frame in done for f in frame["files"]} | {f["manifest"] for f in done}
    on_disk = {str(p.relative_to(out)) for p in out.rglob("*") if p.is_file() and p.name != "render.json"
               and not p.name.startswith(".")}
    assert on_disk == listed
    for frame in done:
        for f in frame["files"]:
            assert (out / f["file"]).stat().st_size == f["bytes"]


def test_partials_left_by_kill_9_are_removed_by_the_next_run(tmp_path):
    out = tmp_path / "out"
    proc = _start(out)
    _wait_for_partials(proc, out)
    proc.kill()
    proc.communicate(timeout=60)
    left = _partials(out)
    assert left
    again = subprocess.run([sys.executable, "-m", "usdrender", "render", str(DEFAULT_SCENE), "-o",
                            str(out), "--res", "16x16", "-p", "forward"], capture_output=True,
                           text=True, timeout=120)
    assert again.returncode == 0, again.stderr
    assert f"removed {len(left)} partial file(s) left by renders that were killed" in again.stderr
    assert str(left[0]) in again.stderr
    assert _partials(out) == []
