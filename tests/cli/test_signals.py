"""SIGTERM, SIGHUP and SIGINT stop a render after the current write, leave no partial file, say
in one line what was complete and exit 128 + the signal number; a later run removes what a
kill -9 left and names it. With --workers and on Dask the workers and tasks stop too, and no
process outlives the run, not even after a kill -9 of the parent."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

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
    # the count is of committed frames, not of frames rendered and still waiting to be written
    assert lines[0].split(" after ")[1].startswith(f"{len(done)} of 400 "), lines[0]
    assert len(done) == len(list(out.glob("render.0*.json")))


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


# --- start-up -------------------------------------------------------------------------------

def _handlers_installed(pid):
    """usdrender's handlers are in: SIGTERM is caught (Python itself catches only SIGINT). They
    go in as one, so a SIGHUP sent the moment SIGTERM's is in still finds its own."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            caught = next(line for line in fh if line.startswith("SigCgt:"))
    except (OSError, StopIteration):
        return True  # gone already: nothing to wait for
    return bool(int(caught.split()[1], 16) >> (signal.SIGTERM - 1) & 1)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT],
                         ids=["SIGTERM", "SIGHUP", "SIGINT"])
def test_a_signal_while_the_program_starts_exits_128_plus_n_with_one_line(tmp_path, signum):
    """While it imports, parses its arguments and loads the pipeline: no traceback, no bare
    kill, nothing written. The script and ``python -m`` alike, several times each."""
    script = [str(Path(sys.executable).with_name("usdrender"))]
    module = [sys.executable, "-m", "usdrender"]
    runs = [(entry, delay) for delay in (0.05, 0.2, 0.4) for entry in (script, module, script)]
    for i, (entry, delay) in enumerate(runs):
        out = tmp_path / f"out{i}"
        spawned = time.monotonic()
        proc = subprocess.Popen([*entry, "render", str(DEFAULT_SCENE), "-o", str(out), "--res",
                                 "16x16", "-p", "forward"], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        time.sleep(max(0.0, delay - (time.monotonic() - spawned)))
        # a loaded machine may not even have run the interpreter's own start-up by then: no
        # program can catch a signal before its first line runs
        deadline = time.monotonic() + 10
        while not _handlers_installed(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.005)
        os.kill(proc.pid, signum)
        _, stderr = proc.communicate(timeout=60)
        name = signal.Signals(signum).name
        assert proc.returncode == 128 + signum, (entry, delay, stderr)
        lines = [line for line in stderr.splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith(f"interrupted: {name}"), (entry, delay, stderr)
        assert "Traceback" not in stderr
        assert _partials(out) == [] and not (out / "beauty.png").exists()


@pytest.mark.parametrize("args", [["--version"], ["render", str(DEFAULT_SCENE), "--res", "16x16", "-o"]],
                         ids=["version", "render"])
def test_a_signal_whose_exception_python_dropped_still_stops_the_program(tmp_path, args):
    """CPython loses an exception a handler raises inside some of its C code (a module's
    compile): the signal is recorded too, so the render does not start (nothing is written),
    and a command that went on exits 128 + n after all."""
    out = tmp_path / "out"
    argv = ["usdrender", *args] + ([str(out)] if args[-1] == "-o" else [])
    code = (f"import sys\nsys.argv = {argv!r}\n"
            "from usdrender import signals\n"
            "from usdrender.cli import main\n"
            "signals._pending = 15  # as if SIGTERM's Stopped had been dropped\n"
            "main()\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 143, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert lines == ["interrupted: SIGTERM"], result.stderr
    assert not out.exists()


def test_the_handlers_are_in_before_the_heavy_imports():
    """What makes the start-up window small: the script's first import installs them, before
    typer, rich or numpy load (the timing test above cannot tell a late install on a loaded
    machine from a slow interpreter)."""
    code = ("import builtins, signal, sys\n"
            "sys.argv = ['usdrender', '--version']\n"
            "real = builtins.__import__\n"
            "def spy(name, *args, **kwargs):\n"
            "    if name.split('.')[0] in ('typer', 'rich', 'numpy', 'click') and \\\n"
            "            signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:\n"
            "        print('late:', name)\n"
            "    return real(name, *args, **kwargs)\n"
            "builtins.__import__ = spy\n"
            "import usdrender.cli\n"
            "print('handled:', signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL)\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert result.stdout.split("\n")[0] == "handled: True", result.stdout + result.stderr


# --- worker processes and Dask tasks ---------------------------------------------------------

WORKER_RANGE = ["--res", "16x16", "--frames", "1:400", "-p", "deferred_basic"]


def _spawn(out, *extra):
    return subprocess.Popen([sys.executable, "-m", "usdrender", "render", str(DEFAULT_SCENE), "-o",
                             str(out), *WORKER_RANGE, *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _committed(out):
    return len(list(out.glob("render.0*.json"))) if out.exists() else 0


def _wait_for_manifests(proc, out, count, timeout=120):
    """Until ``count`` frames are committed: the workers are up and rendering."""
    deadline = time.monotonic() + timeout
    while _committed(out) < count:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, f"fewer than {count} frames in {timeout} s"
        time.sleep(0.02)


def _descendants(pid):
    """(pid, start time) of every process below ``pid`` (psutil when installed, else /proc)."""
    try:
        import psutil
    except ImportError:
        psutil = None
    if psutil is not None:
        return {(p.pid, p.create_time()) for p in psutil.Process(pid).children(recursive=True)}
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            stat = _stat(int(entry))
            if stat is not None:
                children.setdefault(stat[0], []).append(int(entry))
    found, todo = set(), [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            if (stat := _stat(child)) is not None:
                found.add((child, stat[1]))
                todo.append(child)
    return found


def _stat(pid):
    """(parent pid, start time) from /proc/PID/stat; None when it is gone or a zombie."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return None if fields[0] in "ZX" else (int(fields[1]), int(fields[19]))


def _alive(processes):
    """Those of ``processes`` (from _descendants) still running: not gone, not a zombie, and
    not another process that took the pid."""
    try:
        import psutil
    except ImportError:
        psutil = None
    left = set()
    for pid, started in processes:
        if psutil is not None:
            try:
                p = psutil.Process(pid)
                if p.create_time() == started and p.status() != psutil.STATUS_ZOMBIE:
                    left.add(pid)
            except psutil.NoSuchProcess:
                pass
        elif (stat := _stat(pid)) is not None and stat[1] == started:
            left.add(pid)
    return left


def _naming(path):
    """Pids of the processes whose command line names ``path``."""
    found = set()
    for entry in os.listdir("/proc"):
        try:
            with open(f"/proc/{entry}/cmdline", "rb") as fh:
                cmdline = fh.read().decode(errors="replace")
        except OSError:
            continue
        if str(path) in cmdline and _stat(int(entry)) is not None and int(entry) != os.getpid():
            found.add(int(entry))
    return found


def _none_left(processes, out, timeout=15):
    deadline = time.monotonic() + timeout
    while (_alive(processes) or _naming(out)) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(processes), f"left running: {_alive(processes)}"
    assert not _naming(out), f"left running: {_naming(out)}"


def _assert_stopped_cleanly(proc, out, signum, stderr, frames="400"):
    """The documented stop: 128 + n, one line counting the committed frames, no partial file,
    and render.json's done frames exactly the manifests on disk."""
    assert proc.returncode == 128 + signum, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    name = signal.Signals(signum).name
    assert lines[0].startswith(f"interrupted: {name} after "), lines[0]
    assert f"of {frames} frame(s) were rendered; each frame render.json lists as done" in lines[0]
    assert _partials(out) == []
    summary = json.loads((out / "render.json").read_text())
    done = {f["manifest"] for f in summary["frames"] if f["status"] == "done"}
    assert done == {p.name for p in out.glob("render.0*.json")}
    assert lines[0].split(" after ")[1].startswith(f"{len(done)} of ")
    return done


# SIGHUP takes SIGTERM's path (signals.py), tested serially in test_signal_stops_cleanly
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_workers_stop_at_a_signal_and_leave_no_process(tmp_path, signum):
    out = tmp_path / "out"
    proc = _spawn(out, "--workers", "2")
    _wait_for_manifests(proc, out, 2)
    processes = _descendants(proc.pid)
    assert len(processes) >= 3  # two workers and multiprocessing's resource tracker
    before = _committed(out)
    os.kill(proc.pid, signum)
    _, stderr = proc.communicate(timeout=60)  # a hang fails here
    done = _assert_stopped_cleanly(proc, out, signum, stderr)
    # the workers stop at once, not after their queue: the frames in flight are dropped (at
    # most one a worker commits between the count above and the signal). A count, not a time
    # bound: on a loaded machine the stop took 1 s and committed nothing more
    assert len(done) <= before + 2, "the workers went on rendering"
    assert len(done) < 400
    _none_left(processes, out)
    time.sleep(0.3)  # nothing committed after the parent said what was complete
    assert {p.name for p in out.glob("render.0*.json")} == done


def test_workers_and_resource_tracker_end_when_the_parent_is_killed(tmp_path):
    out = tmp_path / "out"
    proc = _spawn(out, "--workers", "2")
    _wait_for_manifests(proc, out, 2)
    processes = _descendants(proc.pid)
    assert len(processes) >= 3
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    _none_left(processes, out)  # PR_SET_PDEATHSIG: SIGTERM; the tracker sees its pipe close
    workers = {str(pid) for pid, _ in processes}
    assert not [p for p in _partials(out) if p.name.split(".partial-")[1].split("@")[0] in workers]


def test_dask_tasks_stop_on_a_signal_to_the_parent(tmp_path, dask_cluster):
    from distributed import Client

    out = tmp_path / "out"
    proc = _spawn(out, "--scheduler", dask_cluster.scheduler_address, "--chunk", "50")
    _wait_for_manifests(proc, out, 2)
    before = _committed(out)
    os.kill(proc.pid, signal.SIGTERM)
    _, stderr = proc.communicate(timeout=90)  # a hang fails here
    done = _assert_stopped_cleanly(proc, out, signal.SIGTERM, stderr)
    # a task stops at its next look at the run's Event (every 0.5 s, a scheduler round trip):
    # measured 2 -> 4 at load 2 and 2 -> 9 at load 7, where the scheduler's loop stalled for
    # 3 s. Each task holds 50 frames, so one that did not stop would commit dozens more
    assert len(done) <= before + 12, "the tasks went on rendering"
    with Client(dask_cluster) as client:  # the tasks ended: none runs, no frame comes after
        deadline = time.monotonic() + 15
        while any(client.processing().values()) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not any(client.processing().values())
    assert {p.name for p in out.glob("render.0*.json")} == done
    assert _partials(out) == []
    assert not _naming(out)


def test_sweep_workers_stop_on_a_signal(tmp_path):
    out = tmp_path / "sweep"
    values = ",".join(str(i / 10) for i in range(60))
    proc = subprocess.Popen([sys.executable, "-m", "usdrender", "sweep", str(DEFAULT_SCENE), "-o",
                             str(out), "--res", "16x16", "-p", "deferred_basic", "--vary",
                             f"tonemap.exposure={values}", "--score", "none", "--yes",
                             "--workers", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + 120
    while len(list(out.glob("*/render.json"))) < 2:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.02)
    processes = _descendants(proc.pid)
    os.kill(proc.pid, signal.SIGTERM)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 143, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("interrupted: SIGTERM"), stderr
    _none_left(processes, out)
    assert _partials(out) == []
