"""The driver's shader cache across processes: `usdrender warmup` fills a folder that a later
render through the same pipeline finds complete, and a folder that cannot be written is a clear
error."""

import subprocess
import sys

import pytest
from helpers.stages import DEFAULT_SCENE

pytestmark = pytest.mark.gl


def _cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "usdrender", *args], capture_output=True,
                          text=True, timeout=300, env=env)


def _files(folder):
    return sorted(p.relative_to(folder) for p in folder.rglob("*") if p.is_file())


def test_warmup_compiles_everything_a_render_then_needs(tmp_path):
    cache = tmp_path / "cache"
    result = _cli("warmup", str(DEFAULT_SCENE), "-p", "deferred_basic", "--shader-cache", str(cache),
                  "--res", "240x135")
    assert result.returncode == 0, result.stderr
    assert "programs for 1 pipeline(s)" in result.stderr and str(cache) in result.stderr
    primed = _files(cache)
    assert len(primed) > 5
    for res in ("240x135", "96x54"):
        render = _cli("render", str(DEFAULT_SCENE), "-p", "deferred_basic", "--res", res, "-o",
                      str(tmp_path / res), "--shader-cache", str(cache))
        assert render.returncode == 0, render.stderr
        assert _files(cache) == primed  # nothing left to compile: the first render starts warm
    other = _cli("render", str(DEFAULT_SCENE), "-p", "forward", "--res", "48x27", "-o",
                 str(tmp_path / "out2"), "--shader-cache", str(cache))
    assert other.returncode == 0 and len(_files(cache)) > len(primed)  # and it is the cache used


def test_an_unwritable_shader_cache_is_exit_2(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for args in (["warmup"], ["render", str(DEFAULT_SCENE), "-o", str(tmp_path / "o")]):
        result = _cli(*args, "--shader-cache", str(blocker / "sub"))
        lines = [line for line in result.stderr.splitlines() if line.strip()]
        assert result.returncode == 2 and len(lines) == 1, result.stderr
        assert "--shader-cache" in lines[0] and "not a writable folder" in lines[0]
        assert not (tmp_path / "o").exists()
