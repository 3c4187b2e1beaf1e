"""`usdrender bench soak` reports resident memory over a frame range through render's own code
(the figure is the benchmark's; this only checks what it records)."""

import json

import pytest
from helpers.stages import DEFAULT_SCENE
from typer.testing import CliRunner

from usdrender.cli import app

pytestmark = pytest.mark.gl


def test_bench_soak_records_memory_per_frame(tmp_path):
    path = tmp_path / "soak.json"
    result = CliRunner().invoke(app, ["bench", "soak", "--stage", str(DEFAULT_SCENE), "--frames", "6",
                                      "--warmup", "2", "--res", "16x16", "-p", "forward", "--json",
                                      str(path)])
    assert result.exit_code == 0, result.output
    doc = json.loads(path.read_text())
    assert (doc["frames"], doc["warmup_frames"], doc["width"], doc["height"]) == (6, 2, 16, 16)
    assert doc["rss_after_warmup_kib"] > 0 and doc["rss_end_kib"] > 0
    assert doc["growth_kib"] == doc["rss_end_kib"] - doc["rss_after_warmup_kib"]
    assert doc["growth_percent"] == 100 * doc["growth_kib"] / doc["rss_after_warmup_kib"]
    fitted = 100 * doc["growth_kib_per_frame"] * (6 - 2) / doc["rss_after_warmup_kib"]
    assert doc["fitted_growth_percent"] == pytest.approx(fitted)
    assert doc["met"] == (doc["fitted_growth_percent"] < doc["target_percent"] == 2.0)
    assert "bench soak: 6 frames at 16x16" in result.output


def test_bench_soak_refuses_a_warmup_as_long_as_the_run(tmp_path):
    result = CliRunner().invoke(app, ["bench", "soak", "--frames", "4", "--warmup", "4"])
    assert result.exit_code == 2 and "--warmup 4: must be at least 0 and below --frames 4" in result.output
