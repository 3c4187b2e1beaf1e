"""tools/cycles_fidelity.py without bpy: its display transform, FLIP, reference cache keys and
table (the renders themselves need Cycles and Storm, so they stay out of the suite)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

TOOL = Path(__file__).resolve().parents[1] / "tools" / "cycles_fidelity.py"


@pytest.fixture
def tool(monkeypatch):
    monkeypatch.syspath_prepend(str(TOOL.parent))  # it imports storm_fidelity, as a script would
    spec = importlib.util.spec_from_file_location("cycles_fidelity", TOOL)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_display_is_the_clipped_srgb_encoding(tool):
    linear = np.array([[[0.0, 0.002, 0.5], [1.0, 4.0, -1.0]]])
    # the sRGB curve: linear below 0.0031308, 1.055 x^(1/2.4) - 0.055 above
    expected = np.array([[[0.0, 12.92 * 0.002, 1.055 * 0.5 ** (1 / 2.4) - 0.055], [1.0, 1.0, 0.0]]])
    np.testing.assert_allclose(tool.display(linear), expected, atol=1e-6)


def test_flip_is_zero_for_one_image_and_grows_with_the_difference(tool):
    rng = np.random.default_rng(1)
    image = rng.uniform(0.05, 0.8, (24, 24, 3))
    assert tool.flip_mean(image, image)[0] == 0.0
    near = tool.flip_mean(image, image * 1.05)[0]
    far = tool.flip_mean(image, image * 1.5)[0]
    assert 0.0 < near < far
    # brighter than 1 is clipped by the display transform: no difference left to see
    assert tool.flip_mean(image + 2.0, image + 3.0)[0] == 0.0


def test_the_cache_key_follows_the_stage_its_textures_and_the_options(tool, tmp_path):
    texture = tmp_path / "sky.exr"
    texture.write_bytes(b"one")
    stage = tmp_path / "stage.usda"
    stage.write_text('#usda 1.0\ndef DomeLight "Sky"\n{\n    asset inputs:texture:file = @./sky.exr@\n}\n')
    script = tmp_path / "ref.py"
    script.write_text("print('render')\n")
    key = tool.cache_key("cycles", script, stage, {"spp": 64})
    assert key == tool.cache_key("cycles", script, stage, {"spp": 64})
    assert key != tool.cache_key("cycles", script, stage, {"spp": 128})
    assert key != tool.cache_key("storm", script, stage, {"spp": 64})
    texture.write_bytes(b"two")
    changed_texture = tool.cache_key("cycles", script, stage, {"spp": 64})
    assert changed_texture != key
    script.write_text("print('render better')\n")
    assert tool.cache_key("cycles", script, stage, {"spp": 64}) != changed_texture


def test_summary_and_table_give_medians_worst_and_targets(tool):
    records = [{"stage": f"s{i}", "direct_usdrender": u, "direct_storm": s, "bounces4_usdrender": b,
                "bounces4_storm": 0.2} for i, (u, s, b) in enumerate([(0.01, 0.1, 0.03), (0.011, 0.005, 0.05),
                                                                      (0.03, 0.2, 0.09)])]
    totals = tool.summary(records)
    assert totals["direct_usdrender_median"] == 0.011 and totals["direct_usdrender_worst"] == 0.03
    assert totals["direct_targets_met"] is True
    assert totals["bounces4_targets_met"] is False  # 0.09 > 0.08 on one stage
    assert totals["direct_closer_than_storm"] == ["s0", "s2"]

    class Args:
        width, spp_direct, spp_bounces = 128, 512, 512

    text = tool.table(records, totals, Args)
    assert "| s1 | 0.011 | 0.005 | 0.050 | 0.200 |" in text
    assert "| **median** | **0.011** | **0.100** | **0.050** | **0.200** |" in text
