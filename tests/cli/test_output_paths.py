"""A stage cannot write outside -o: RenderProduct names are resolved and checked before anything
renders; colliding names are refused; a failed commit leaves no final-named file; partial files
of killed runs are cleaned up."""

import json
import os
import subprocess
import sys

import pytest
from helpers.stages import write_stage
from typer.testing import CliRunner

from usdrender.cli import app
from usdrender.errors import InputError
from usdrender.output.files import Staging

pytestmark = pytest.mark.gl


def _products_stage(folder, *names):
    """A cube under a camera, with one RenderProduct (of the beauty) per name."""
    products = "".join(f'''
        def RenderProduct "P{i}" {{
            token productName = "{name}"
            rel orderedVars = </Render/Vars/color>
        }}''' for i, name in enumerate(names))
    rels = ", ".join(f"</Render/Main/P{i}>" for i in range(len(names)))
    path = write_stage(folder, f'''
def Camera "Cam" {{
    double3 xformOp:translate = (0, 0, 8)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
def Cube "Box" {{
}}
def Scope "Render" {{
    def RenderSettings "Main" {{
        int2 resolution = (16, 16)
        rel products = [{rels}]{products}
    }}
    def Scope "Vars" {{
        def RenderVar "color" {{
            string sourceName = "Ci"
        }}
    }}
}}
''')
    path.write_text(path.read_text().replace(
        "metersPerUnit = 1\n", 'metersPerUnit = 1\n    renderSettingsPrimPath = "/Render/Main"\n'))
    return path


def _files(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def _render(stage, out, *extra):
    return CliRunner().invoke(app, ["render", str(stage), "-o", str(out), "-p", "forward", *extra])


@pytest.mark.parametrize("names, message", [
    (["../escape.exr"], "/Render/Main/P0.productName '../escape.exr': resolves to {root}/escape.exr, "
                        "outside the output folder {root}/out"),
    (["a/../../escape.exr"], "/Render/Main/P0.productName 'a/../../escape.exr': resolves to "
                             "{root}/escape.exr, outside"),
    (["{root}/escape.exr"], "/Render/Main/P0.productName '{root}/escape.exr': an absolute path; only "
                            "names inside the output folder are written unless --allow-absolute-products"),
    (["x.exr", "x.exr"], "/Render/Main/P1.productName 'x.exr': writes {root}/out/x.exr, as "
                         "/Render/Main/P0.productName 'x.exr' does"),
    (["Shot.exr", "shot.exr"], "/Render/Main/P1.productName 'shot.exr': writes {root}/out/shot.exr, as "
                               "/Render/Main/P0.productName 'Shot.exr' does"),
    (["render.json"], "/Render/Main/P0.productName 'render.json': writes {root}/out/render.json, as the "
                      "manifest does"),
    ([""], "/Render/Main/P0.productName 'P0': usdrender writes EXR AOVs (.exr) and the display image"),
    (["."], "/Render/Main/P0.productName '.': is the output folder itself"),
    (["sub/"], "/Render/Main/P0.productName 'sub/': names a folder, not a file"),
    (["a.exr", "a.exr/b.exr"], "/Render/Main/P1.productName 'a.exr/b.exr': {root}/out/a.exr/b.exr would "
                               "be a file of one output and a folder of another"),
])
def test_bad_product_names_are_refused_before_rendering(tmp_path, names, message):
    root = tmp_path
    stage = _products_stage(tmp_path, *(n.format(root=root) for n in names))
    before = _files(tmp_path)
    result = _render(stage, tmp_path / "out")
    assert result.exit_code == 2, result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: " + message.format(root=root)), result.output
    assert _files(tmp_path) == before  # nothing written anywhere, -o not even made


def test_a_symlink_that_leads_out_is_refused(tmp_path):
    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    out.mkdir()
    elsewhere.mkdir()
    (out / "link").symlink_to(elsewhere)
    result = _render(_products_stage(tmp_path, "link/x.exr"), out)
    assert result.exit_code == 2 and f"resolves to {elsewhere}/x.exr, outside" in result.output
    assert list(elsewhere.iterdir()) == []


def test_frames_that_would_write_one_file_are_refused(tmp_path):
    result = _render(_products_stage(tmp_path, "x.$F4.exr"), tmp_path / "out", "--frames", "1.0001,1.0002")
    assert result.exit_code == 2
    assert "/Render/Main/P0.productName at frame 1.0002 'x.0001.000.exr': writes" in result.output
    assert "as /Render/Main/P0.productName at frame 1.0001 'x.0001.000.exr' does" in result.output
    assert not [p for p in (tmp_path / "out").rglob("*")]  # (a frame range locks the folder first)


def test_absolute_products_when_allowed_are_written_and_recorded(tmp_path):
    target = tmp_path / "abs" / "shot.exr"
    stage = _products_stage(tmp_path, str(target), "inside.png")
    result = _render(stage, tmp_path / "out", "--allow-absolute-products")
    assert result.exit_code == 0, result.output
    assert target.is_file() and (tmp_path / "out" / "inside.png").is_file()
    manifest = json.loads((tmp_path / "out" / "render.json").read_text())
    assert manifest["absolute_products"] == [str(target)]
    assert not [p for p in tmp_path.rglob("*") if ".partial-" in p.name]


def test_a_failed_commit_puts_every_file_back(tmp_path, monkeypatch):
    """The second rename fails (as on a file another user owns in a sticky folder): the first
    file is put back as it was and no new or partial file is left."""
    (tmp_path / "a.exr").write_text("old a")
    (tmp_path / "b.exr").write_text("old b")
    staging = Staging(tmp_path)
    for name in ("a.exr", "b.exr", "c.exr"):
        staging.temp_path(name).write_text(f"new {name}")
    real_replace = os.replace

    def replace(src, dst):
        if str(dst).endswith("/b.exr") and "partial" in str(src) and "previous" not in str(src):
            raise PermissionError(1, "Operation not permitted", str(dst))
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(InputError, match=r"b\.exr: cannot move the output into place \(Operation not "
                                         r"permitted\); nothing was written"):
        staging.commit()
    monkeypatch.undo()
    assert _files(tmp_path) == ["a.exr", "b.exr"]
    assert (tmp_path / "a.exr").read_text() == "old a" and (tmp_path / "b.exr").read_text() == "old b"


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_stale_partials_of_dead_processes_are_removed_and_named(tmp_path, capsys):
    from usdrender.output.files import HOST, remove_stale_partials

    dead = _dead_pid()
    stale = [tmp_path / f".beauty.partial-{dead}.exr", tmp_path / f".depth.0001.partial-{dead}@{HOST}.exr"]
    kept = [tmp_path / f".beauty.partial-{os.getppid()}@{HOST}.exr",  # alive
            tmp_path / f".beauty.partial-{dead}@other-node.exr",  # another host: may be alive
            tmp_path / "beauty.exr"]
    for p in stale + kept:
        p.write_text("x")
    assert sorted(remove_stale_partials([tmp_path])) == sorted(stale)
    assert sorted(p for p in tmp_path.iterdir()) == sorted(kept)
    assert "removed 2 partial file(s) left by renders that were killed" in capsys.readouterr().err


def test_a_render_cleans_its_folder_first(tmp_path):
    from usdrender.output.files import HOST

    out = tmp_path / "out"
    out.mkdir()
    stale = out / f".beauty.partial-{_dead_pid()}@{HOST}.exr"
    stale.write_text("left by kill -9")
    result = _render(_products_stage(tmp_path, "beauty.exr"), out)
    assert result.exit_code == 0, result.output
    assert not stale.exists() and str(stale) in result.output
