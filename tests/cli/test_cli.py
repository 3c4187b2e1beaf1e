"""The command line as users and CI drive it: exit codes, one-line errors, no partial output.
Most cases run in-process (typer's CliRunner); a few smoke tests start the real program."""

import subprocess
import sys

import pytest
from helpers.cli import invoke
from helpers.stages import DEFAULT_SCENE
from typer.testing import CliRunner

from usdrender.cli import app

pytestmark = pytest.mark.gl


def run_process(*args, env=None):
    return subprocess.run([sys.executable, "-m", "usdrender", *args], capture_output=True,
                          text=True, env=env, timeout=120)


def test_render_success_writes_outputs(tmp_path):
    """Smoke test: the installed module as a process."""
    out = tmp_path / "out"
    result = run_process("render", str(DEFAULT_SCENE), "-o", str(out), "--res", "48x27")
    assert result.returncode == 0, result.stderr
    assert (out / "beauty.png").is_file() and (out / "render.json").is_file()


@pytest.mark.parametrize("args, message", [
    (["render", "missing.usda"], "missing.usda: no such stage file"),
    (["render", str(DEFAULT_SCENE), "--res", "0x10"], "--res 0x10: each side must be"),
    (["render", str(DEFAULT_SCENE), "--res", "16384x16384"], "needs about"),
    (["render", str(DEFAULT_SCENE), "--camera", "/Nope"], "--camera /Nope: no UsdGeomCamera"),
    (["render", str(DEFAULT_SCENE), "--set", "lighting.bogus=1"], "--set lighting.bogus=1: unknown key"),
    (["render", str(DEFAULT_SCENE), "-p", "nosuch"], "nosuch: no such pipeline file"),
    (["render", str(DEFAULT_SCENE), "--view", "Nope"], "colour.view: 'Nope' is not a view"),
])
def test_bad_input_exits_2_with_one_line(tmp_path, args, message):
    result = invoke(*args, "-o", str(tmp_path / "out"))
    assert result.returncode == 2
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and message in lines[0], result.stderr
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "out").exists()


def test_broken_stage_and_no_geometry(tmp_path):
    broken = tmp_path / "broken.usda"
    broken.write_text("#usda 1.0\ndef Xform \"A\" {\n  junk junk\n")
    empty = tmp_path / "empty.usda"
    empty.write_text('#usda 1.0\ndef Xform "A" {\n}\n')
    for stage, message in ((broken, "cannot open stage"), (empty, "no renderable geometry")):
        result = invoke("render", str(stage), "-o", str(tmp_path / "out"))
        assert result.returncode == 2 and message in result.stderr
        assert not (tmp_path / "out").exists()


def test_unwritable_output_folder(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    result = invoke("render", str(DEFAULT_SCENE), "-o", str(blocker / "sub"))
    assert result.returncode == 2
    assert "exists and is not a folder" in result.stderr
    assert blocker.read_text() == "not a folder"


def test_debug_shows_traceback():
    """Smoke test: --debug's traceback reaches a real process's stderr."""
    result = run_process("--debug", "render", "missing.usda")
    assert result.returncode == 2 and "Traceback" in result.stderr


def test_internal_error_exits_1(monkeypatch, tmp_path):
    import usdrender.render as render_module

    def boom(req):
        raise RuntimeError("kaboom")

    monkeypatch.setattr(render_module, "render", boom)
    result = CliRunner().invoke(app, ["render", str(DEFAULT_SCENE), "-o", str(tmp_path)])
    assert result.exit_code == 1
    assert "internal error: RuntimeError: kaboom" in result.output


def test_missing_egl_is_one_clear_line(monkeypatch, tmp_path):
    import moderngl

    def no_egl(**kwargs):
        raise Exception("libEGL.so: cannot open shared object file")

    monkeypatch.setattr(moderngl, "create_standalone_context", no_egl)
    result = CliRunner().invoke(app, ["render", str(DEFAULT_SCENE), "-o", str(tmp_path / "o"),
                                      "--res", "16x16"])
    assert result.exit_code == 2
    assert "install the system packages libegl1 libegl-mesa0 libgl1-mesa-dri" in result.output
    assert not (tmp_path / "o").exists()


def test_version_help_and_doctor():
    """Smoke test: --version and --help from a real process; doctor in-process."""
    assert run_process("--version").stdout.strip().startswith("usdrender ")
    assert run_process("--help").returncode == 0
    for args in (["render", "--help"], ["doctor", "--help"], ["bench", "frame", "--help"]):
        assert invoke(*args).returncode == 0
    doctor = invoke("doctor")
    assert doctor.returncode == 0, doctor.stderr
    for key in ("GL renderer", "USD", "OpenColorIO", "OpenImageIO", "OCIO config"):
        assert key in doctor.stdout


def test_info_json_lists_what_a_render_contains(tmp_path):
    import json

    result = invoke("info", str(DEFAULT_SCENE), "--json")
    assert result.returncode == 0, result.stderr
    info = json.loads(result.stdout)
    assert info["cameras"] == ["/World/Camera"]
    assert {light["kind"] for light in info["lights"]} == {"distant", "sphere", "rect"}
    assert all(light["shadow"]["enable"] for light in info["lights"])
    assert len(info["materials"]) == 6 and info["meshes"] == 6 and info["triangles"] > 30000
    table = invoke("info", str(DEFAULT_SCENE))
    assert table.returncode == 0 and "/World/Camera" in table.stdout
    assert invoke("info", "missing.usda").returncode == 2


def test_strict_turns_stage_problems_into_exit_2(tmp_path):
    stage = tmp_path / "bad.usda"
    stage.write_text('#usda 1.0\ndef Mesh "Bad" {\n int[] faceVertexCounts = [3]\n'
                     ' int[] faceVertexIndices = [0, 1, 9]\n'
                     ' point3f[] points = [(0,0,0), (1,0,0), (0,1,0)]\n}\n'
                     'def Cube "Good" {\n}\n')
    ok = invoke("render", str(stage), "-o", str(tmp_path / "a"), "--res", "16x16")
    assert ok.returncode == 0 and "/Bad: face counts and indices do not match" in ok.stderr
    strict = invoke("render", str(stage), "-o", str(tmp_path / "b"), "--res", "16x16", "--strict")
    assert strict.returncode == 2 and "--strict: /Bad: face counts" in strict.stderr
    assert not (tmp_path / "b").exists()


def test_bench_storm_names_what_it_needs(tmp_path, monkeypatch):
    """Without a bpy venv's python, `bench storm` says how to make one (exit 2, one line); with a
    missing one it names the file."""
    monkeypatch.delenv("USDRENDER_STORM_PYTHON", raising=False)
    result = CliRunner().invoke(app, ["bench", "storm", "--json", str(tmp_path / "s.json")])
    assert result.exit_code == 2 and "--storm-python" in result.output and "pip install bpy" in result.output
    missing = tmp_path / "nope" / "python"
    result = CliRunner().invoke(app, ["bench", "storm", "--storm-python", str(missing)])
    assert result.exit_code == 2 and f"{missing}: no such file" in result.output
    assert "Traceback" not in result.output and not (tmp_path / "s.json").exists()
