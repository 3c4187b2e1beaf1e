"""A frame's progress event goes out when that frame commits, not later in a batch: serially,
with --workers and on Dask (where a task renders --chunk frames) alike. A farm manager reading
`--progress json` sees each frame as soon as it is on disk."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from helpers.stages import small_lit_stage

pytestmark = pytest.mark.gl
STAGE: dict = {}  # the ranges' stage: small, the frames' bookkeeping is the point


@pytest.fixture(scope="module", autouse=True)
def _small_stage(tmp_path_factory):
    STAGE["path"] = small_lit_stage(tmp_path_factory.mktemp("stage"), glass=False)
ROUNDING_S = 0.002  # events carry their time to the millisecond


def _run(out, frames, *extra):
    """Run a range with --progress json, reading its events line by line as they come; the
    frame events by frame, and the frames' records from render.json in commit order."""
    proc = subprocess.Popen([sys.executable, "-m", "usdrender", "render", str(STAGE["path"]), "-o",
                             str(out), "--res", "16x16", "--frames", frames, "-p", "deferred_basic",
                             "--progress", "json", *extra],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    events, other = {}, []
    for line in proc.stderr:
        if line.startswith("{") and (event := json.loads(line))["event"] == "frame":
            assert event["frame"] not in events, f"two events for frame {event['frame']}"
            events[event["frame"]] = event
        else:
            other.append(line)
    assert proc.wait(timeout=300) == 0, "".join(other)
    frames_done = json.loads((out / "render.json").read_text())["frames"]
    assert {f["frame"] for f in frames_done} == set(events)
    return events, sorted(frames_done, key=lambda f: f["committed_at"])


def _commits_before_event(events, commits):
    """For each frame: how many other frames committed after it and before its event."""
    between = {}
    for f in commits:
        event = events[f["frame"]]
        assert event["status"] == "done"
        assert event["time"] >= f["committed_at"] - ROUNDING_S  # not before its commit
        between[f["frame"]] = sum(f["committed_at"] < g["committed_at"] <= event["time"]
                                  for g in commits)
    return between


def test_serial_frames_are_reported_before_the_next_one_renders(tmp_path):
    events, commits = _run(tmp_path / "out", "1:6")
    assert [f["frame"] for f in commits] == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    assert max(_commits_before_event(events, commits).values()) == 0, events
    for this, following in zip(commits, commits[1:], strict=False):
        # this frame was committed and reported before the next one began, not while it rendered
        assert this["committed_at"] <= following["started_at"] < following["committed_at"]
        assert events[this["frame"]]["time"] <= following["started_at"] + ROUNDING_S, events


def test_worker_frames_are_reported_as_each_commits(tmp_path):
    events, commits = _run(tmp_path / "out", "1:8", "--workers", "2")
    # one frame in flight per worker: while the parent reports one frame, the other worker may
    # commit its frame and, once reported, one more; a batch would let many through
    assert max(_commits_before_event(events, commits).values()) <= 2, events


def test_dask_frames_are_reported_as_each_commits_not_when_their_chunk_ends(tmp_path, dask_cluster):
    events, commits = _run(tmp_path / "out", "1:24", "--scheduler", dask_cluster.scheduler_address,
                           "--chunk", "8")
    # reported at the end of each chunk, a chunk's first frame would wait for its seven others
    # (and the other worker's frames meanwhile)
    assert max(_commits_before_event(events, commits).values()) <= 3, events
