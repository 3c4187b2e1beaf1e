"""A sweep's scores (usdrender/sweep/scoring.py) are the compare engine's answers, whether the
worker process or the sweep's own process computed them, in the variants' order whatever order
they were committed in (the baseline last, too); a file that cannot be read is compare's exit 4;
--score none compares nothing."""

from __future__ import annotations

import time

import numpy as np
import pytest

from usdrender.compare import compare
from usdrender.output.images import write_png
from usdrender.sweep.scoring import WORKERS, Scorer


def _variants(folder, count: int) -> list[str]:
    rng = np.random.default_rng(7)
    base = rng.random((36, 64, 3)).astype(np.float32)
    names = []
    for i in range(count):
        name = f"v{i}"
        (folder / name).mkdir()
        write_png(folder / name / "beauty.png", np.clip(base + 0.05 * i * rng.random(base.shape), 0, 1))
        names.append(name)
    return names


@pytest.mark.parametrize("worker", [True, False])
def test_scores_are_the_compare_engines_in_order(tmp_path, worker):
    names = _variants(tmp_path, 5)
    scorer = Scorer(tmp_path, "v3", None, "flip", worker=worker)
    for name in ["v0", "v1", "v2", "v4", "v3"]:  # the baseline committed last
        scorer.committed(name)
    deadline = time.monotonic() + 60
    while worker and scorer.in_worker == 0 and time.monotonic() < deadline:
        time.sleep(0.02)  # let the worker score one at least: both paths are checked
    scores, sheet = scorer.results(names, lambda: "laid out")
    assert (scorer.in_worker > 0) == worker
    assert sheet == "laid out"
    for name, got in zip(names, scores, strict=True):
        expected = compare(tmp_path / "v3" / "beauty.png", tmp_path / name / "beauty.png",
                           always_flip=True)
        assert got["flip"] == expected.results[0].metrics.flip_mean
        # no thresholds: a difference is a score, not a failure
        assert got["exit_code"] == 0 and expected.exit_code == (0 if name == "v3" else 2)
        assert got["status"] == ("same" if name == "v3" else "differs")
    assert scores[3]["flip"] == 0.0 and min(s["flip"] for i, s in enumerate(scores) if i != 3) > 0


def test_an_unreadable_variant_is_compares_exit_4(tmp_path):
    names = _variants(tmp_path, 3)
    (tmp_path / "v2" / "beauty.png").write_bytes(b"not a png")
    scorer = Scorer(tmp_path, "v0", None, "flip")
    for name in names:
        scorer.committed(name)
    scores, _ = scorer.results(names)
    assert scores[0]["exit_code"] == 0 and scores[1]["exit_code"] != 4
    assert scores[2] == {"status": "unreadable", "exit_code": 4, "flip": None,
                         "results": {"beauty.png": "unreadable"}}


def test_score_none_compares_nothing(tmp_path):
    names = _variants(tmp_path, 2)
    scorer = Scorer(tmp_path, "v0", None, "none")
    for name in names:
        scorer.committed(name)
    scores, _ = scorer.results(names)
    assert [s["status"] for s in scores] == ["not compared"] * 2 and scorer.in_worker == 0


def test_a_dead_worker_leaves_its_variants_to_the_sweeps_process(tmp_path):
    """A worker that cannot start or is killed (a signal) breaks nothing: what it did not score
    is scored in the sweep's own process, with the same answers."""
    import os
    import signal

    names = _variants(tmp_path, 3)
    scorer = Scorer(tmp_path, "v0", None, "flip")
    deadline = time.monotonic() + 60
    while len(scorer._pool._processes) < WORKERS and time.monotonic() < deadline:
        time.sleep(0.02)
    for pid in list(scorer._pool._processes):  # every worker
        os.kill(pid, signal.SIGKILL)
    for name in names:
        scorer.committed(name)
    scores, _ = scorer.results(names)
    assert scorer.in_worker == 0
    for name, got in zip(names, scores, strict=True):
        expected = compare(tmp_path / "v0" / "beauty.png", tmp_path / name / "beauty.png",
                           always_flip=True)
        assert got["flip"] == expected.results[0].metrics.flip_mean
