"""Hostile YAML (pipelines, thresholds, --set values) is refused with exit 2 (compare: 4), one
line naming the file and line, before USD or OpenGL are imported, in bounded time and memory."""

import os
import resource
import signal
import subprocess
import sys

import pytest
from helpers.stages import DEFAULT_SCENE
from typer.testing import CliRunner

from usdrender.cli import app
from usdrender.errors import InputError
from usdrender.pipeline import load_pipeline

pytestmark = pytest.mark.gl

# 341 bytes that expand to 9^9 (390 million) strings
BILLION_LAUGHS = "version: 1\npasses: [{display: {}}]\na: &a [l,l,l,l,l,l,l,l,l]\n" + "".join(
    f"{c}: &{c} [{','.join([f'*{p}'] * 9)}]\n" for p, c in zip("abcdefgh", "bcdefghi", strict=True))

HEAVY = ("pxr", "moderngl", "PyOpenColorIO", "OpenImageIO")


def _limit_memory():
    resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))  # main grew to 3-6 GiB


def test_alias_bomb_is_refused_before_any_heavy_import(tmp_path):
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text(BILLION_LAUGHS)
    assert len(BILLION_LAUGHS) < 400
    code = ("import atexit, sys\n"
            f"atexit.register(lambda: print('imported:', [m for m in {HEAVY!r} if m in sys.modules],"
            " file=sys.stderr))\n"
            "from usdrender.cli import main\n"
            f"sys.argv = ['usdrender', 'render', {str(DEFAULT_SCENE)!r}, '-p', {str(bomb)!r}, '-o', "
            f"{str(tmp_path / 'out')!r}]\n"
            "main()\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=60, preexec_fn=_limit_memory)
    assert result.returncode == 2, result.stderr[-2000:]
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert lines[0].startswith(f"error: {bomb}:"), result.stderr
    assert "aliases expanded" in lines[0]
    assert lines[1] == "imported: []"
    assert not (tmp_path / "out").exists()


def _cli(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def _one_line(result) -> str:
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1, result.output
    assert "Traceback" not in result.output
    return lines[0]


BASIC = "version: 1\nresolution: [16, 16]\npasses:\n  - forward: {}\n  - tonemap: {source: lighting}\n" \
        "  - display: {}\naovs: []\n"


@pytest.mark.parametrize("text, message", [
    ("passes: " + "[" * 1000 + "]" * 1000, "pipe.yaml:1: YAML over a limit (nested deeper than 64 levels)"),
    ("a: &a [*a]\npasses: [{display: {}}]\n", "pipe.yaml:1: invalid YAML (alias *a refers to a node"),
    (BASIC + "resolution: [32, 32]\n", "pipe.yaml:8: invalid YAML (duplicate key 'resolution' (first "
     "at line 2))"),
    (BASIC.replace("forward: {}", "forward: {ambient: [0.1, 0.1, 0.1], ambient: [1, 1, 1]}"),
     "pipe.yaml:4: invalid YAML (duplicate key 'ambient' (first at line 4))"),
    (b"version: 1\n# caf\xe9\npasses: [{display: {}}]\n", "pipe.yaml:2:6: not UTF-8 text (byte 0xe9)"),
    ("version: 1\nx: 2001-02-30\n", "pipe.yaml: invalid YAML value (day is out of range for month)"),
    ("version: \x00\n", "pipe.yaml:1: invalid YAML (unacceptable character #x0000)"),
])
def test_hostile_pipeline_is_one_line_and_exit_2(tmp_path, text, message):
    path = tmp_path / "pipe.yaml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    result = _cli("render", DEFAULT_SCENE, "-p", path, "-o", tmp_path / "out")
    assert result.exit_code == 2, result.output
    assert _one_line(result) == f"error: {tmp_path}/{message}" or \
        _one_line(result).startswith(f"error: {tmp_path}/{message}"), result.output
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("kind, make", [
    ("a FIFO", lambda p: os.mkfifo(p)),
    ("a folder", lambda p: p.mkdir()),
])
def test_a_pipeline_that_is_not_a_regular_file_is_refused_without_waiting(tmp_path, kind, make):
    """A FIFO opened for reading waits for a writer: it must be refused, not read (SIGALRM
    fails the test rather than hang the suite if it is opened)."""
    make(tmp_path / "pipe.yaml")
    (tmp_path / "child.yaml").write_text("extends: pipe.yaml\n")
    for name in ("pipe.yaml", "child.yaml"):
        signal.signal(signal.SIGALRM, signal.default_int_handler)
        signal.alarm(30)
        try:
            result = _cli("render", DEFAULT_SCENE, "-p", tmp_path / name, "-o", tmp_path / "out")
        finally:
            signal.alarm(0)
            signal.signal(signal.SIGALRM, signal.SIG_DFL)
        assert result.exit_code == 2, result.output
        assert _one_line(result) == f"error: {tmp_path}/pipe.yaml: cannot read pipeline ({kind}, " \
                                    "not a regular file)"


def test_size_limit(tmp_path):
    from usdrender import yaml_safe

    path = tmp_path / "big.yaml"
    path.write_text(BASIC + "# padding\n" * (yaml_safe.MAX_BYTES // 10))
    with pytest.raises(InputError, match=r"big\.yaml: 1,048,\d+ bytes, over the 1,048,576-byte limit"):
        load_pipeline(str(path))


def test_set_value_limits(tmp_path):
    deep = _cli("render", DEFAULT_SCENE, "--set", "lighting.ambient=" + "[" * 500, "-o", tmp_path / "o")
    assert deep.exit_code == 2
    assert _one_line(deep).startswith("error: --set lighting.ambient=[[[")
    assert "YAML over a limit (nested deeper than 64 levels)" in deep.output
    bomb = "[" + ",".join(["&a [1,1,1,1,1,1,1,1,1,1]"] + ["*a"] * 20000) + "]"
    many = _cli("render", DEFAULT_SCENE, "--set", f"lighting.ambient={bomb}", "-o", tmp_path / "o")
    assert many.exit_code == 2 and "aliases expanded" in many.output


def test_aliases_within_the_limits_work_and_are_not_shared(tmp_path):
    path = tmp_path / "alias.yaml"
    path.write_text("version: 1\npasses:\n  - forward: &shade {ambient: [0.1, 0.1, 0.1]}\n"
                    "  - transparent: {<<: *shade, source: lighting, depth: forward.depth}\n"
                    "  - tonemap: {source: hdr.transparent}\n  - display: {}\naovs: []\n")
    pipeline = load_pipeline(str(path), ["forward.ambient=[0.5, 0.5, 0.5]"])
    assert pipeline.pass_named("forward").params.ambient == (0.5, 0.5, 0.5)
    assert pipeline.pass_named("transparent").params.ambient == (0.1, 0.1, 0.1)
    plain = tmp_path / "plain.yaml"  # a bare alias: PyYAML hands both passes the same dict
    plain.write_text("version: 1\nresolution: &r [16, 16]\nx: *r\npasses:\n"
                     "  - forward: &p {ambient: [0.1, 0.1, 0.1]}\n  - lighting: *p\n"
                     "  - display: {}\naovs: []\n")
    from usdrender import yaml_safe

    raw = yaml_safe.read_yaml(plain, "pipeline")[0]
    assert raw["passes"][0]["forward"] == raw["passes"][1]["lighting"]
    assert raw["passes"][0]["forward"] is not raw["passes"][1]["lighting"]


def test_thresholds_file_is_checked_the_same_way_exit_4(tmp_path):
    ref = tmp_path / "ref"
    ref.mkdir()
    config = tmp_path / "t.yaml"
    config.write_text("depth*: {fail: 0.1}\n'*.png': {fail: 0.1}\ndepth*: {fail: 0.2}\n")
    result = _cli("compare", ref, ref, "--config", config)
    assert result.exit_code == 4
    assert _one_line(result) == f"error: {config}:3: invalid YAML (duplicate key 'depth*' (first at " \
                                "line 1))"
    config.write_text(BILLION_LAUGHS.split("\n", 2)[2])
    result = _cli("compare", ref, ref, "--config", config)
    assert result.exit_code == 4 and "aliases expanded" in _one_line(result)
