"""`usdrender sweep`: a 3 x 2 sweep in one session with its folders, sweep.json, contact sheet and
index (loaded in headless Chromium), variants pixel-identical to separate renders and to a sweep
that runs every pass (--no-reuse), user GLSL passes varied by their uniforms, bad values named
before anything renders, and the baseline comparison driving the exit code."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys

import numpy as np
import OpenImageIO as oiio
import pytest
from helpers.stages import DEFAULT_SCENE, REPO, small_lit_stage

pytestmark = pytest.mark.gl
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
RES = "64x36"
VARY = ["--vary", "ssao.radius=0.1,0.5,2", "--vary", "tonemap.operator=reinhard,agx"]


def _cli(*args, **kwargs):
    return subprocess.run([sys.executable, "-m", "usdrender", *args], capture_output=True,
                          text=True, timeout=600, **kwargs)


def _pixels(path):
    return oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT)


@pytest.fixture(scope="module")
def small_stage(tmp_path_factory):
    """Every pass of the default pipeline at work, on a few hundred triangles: a sweep's
    mechanics, not the default scene's picture, are what these tests check."""
    return small_lit_stage(tmp_path_factory.mktemp("stage"))


@pytest.fixture(scope="module")
def sweep_3x2(tmp_path_factory, small_stage):
    out = tmp_path_factory.mktemp("sweep") / "out"
    result = _cli("sweep", str(small_stage), "-o", str(out), "--res", RES, *VARY,
                  "--sheet", "beauty,ssao")
    assert result.returncode == 0, result.stderr
    return out, json.loads((out / "sweep.json").read_text()), result


def test_a_3x2_sweep_writes_six_folders_one_session_a_sheet_and_a_table(sweep_3x2):
    out, summary, result = sweep_3x2
    names = [v["name"] for v in summary["variants"]]
    assert len(names) == 6 and len(set(names)) == 6
    assert names[0] == "ssao.radius=0.1__tonemap.operator=reinhard"
    for v in summary["variants"]:
        assert (out / v["folder"] / "beauty.png").is_file() and (out / v["folder"] / "render.json").is_file()
        assert set(v["params"]) == {"ssao.radius", "tonemap.operator"} and v["total_ms"] > 0
        assert {"pass_ms", "rss_mib", "peak_rss_mib", "files", "compare"} <= set(v)
    assert summary["session"]["stage_opens"] == 1 and summary["session"]["gl_contexts"] == 1
    # only the tone map changes from the first variant to the second: the rest stands
    assert summary["session"]["reuse_results"] and summary["session"]["graphs_built"] == 1
    assert summary["variants"][0]["reused"] == []
    assert summary["session"]["files_copied"] >= 5 * 6  # the G-buffer's at least, unchanged
    assert summary["variants"][1]["reused"] == [
        "gbuffer", "ssao", "shadows", "shadow_mask", "dome", "dome_visibility", "dome_occlusion",
        "indirect_maps", "lighting", "ssr", "transparent", "bloom"]
    assert list(summary["variants"][1]["pass_ms"]) == ["tonemap", "display"]
    assert summary["variants"][0]["compare"]["flip"] == 0.0  # the baseline against itself
    assert summary["variants"][1]["compare"]["flip"] > 0.05  # agx against reinhard
    # without thresholds the variants are scored as differences, not failed: exit 0
    assert [v["compare"]["status"] for v in summary["variants"]] == ["same"] + ["differs"] * 5
    assert summary["exit_code"] == 0
    assert "ssao.radius=2__tonemap.operator=agx" in result.stderr  # the printed table
    for v in summary["variants"]:  # the index's pictures: beauty.png itself, the AO false-coloured
        preview = out / "previews" / v["folder"]
        np.testing.assert_array_equal(_pixels(preview / "beauty.png"),
                                      _pixels(out / v["folder"] / "beauty.png"))
        assert _pixels(preview / "ssao.png").shape == (36, 64, 3)
    sheet = _pixels(out / "contact_sheet.png")
    layout = summary["sheet"]
    cell_w, cell_h = layout["cell"]
    label = layout["label_height"]
    assert sheet.shape[:2] == (label + 6 * (label + cell_h), 2 * cell_w)
    for row in range(6):  # each row's label strip has text in it, and a picture below it
        top = label + row * (label + cell_h)
        strip = sheet[top:top + label, : cell_w]
        assert (strip.max(-1) > 0.5).sum() > 30, f"row {row} has no label"
        assert sheet[top + label:top + label + cell_h].std() > 0.02


def test_variants_equal_separate_renders_of_the_same_values(sweep_3x2, small_stage, tmp_path):
    out, summary, _ = sweep_3x2
    for v in (summary["variants"][0], summary["variants"][5]):
        sets = [x for key, value in v["labels"].items() for x in ("--set", f"{key}={value}")]
        alone = tmp_path / v["name"]
        assert _cli("render", str(small_stage), "-o", str(alone), "--res", RES, *sets).returncode == 0
        for path in sorted(alone.glob("*.exr")) + sorted(alone.glob("*.png")):
            np.testing.assert_array_equal(_pixels(out / v["folder"] / path.name), _pixels(path),
                                          err_msg=f"{v['name']}/{path.name}")


def test_no_reuse_runs_every_pass_for_the_same_files(sweep_3x2, small_stage, tmp_path):
    """... and writes every file itself, which gives the bytes the reusing sweep copied."""
    reused, _, _ = sweep_3x2
    out = tmp_path / "out"
    result = _cli("sweep", str(small_stage), "-o", str(out), "--res", RES, "--no-reuse", "--score",
                  "none", "--vary", "ssao.radius=0.1", "--vary", "tonemap.operator=reinhard,agx")
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "sweep.json").read_text())
    assert not summary["session"]["reuse_results"] and summary["session"]["graphs_built"] == 1
    for v in summary["variants"]:
        assert v["reused"] == [] and len(v["pass_ms"]) == 14  # with the passes it adds (maps, mask, resolve)
        for path in sorted((out / v["folder"]).glob("*.exr")) + [out / v["folder"] / "beauty.png"]:
            assert path.read_bytes() == (reused / v["folder"] / path.name).read_bytes(), path
    assert summary["session"]["files_copied"] == 0


def test_the_index_loads_every_image_in_headless_chromium(sweep_3x2, tmp_path):
    out, summary, _ = sweep_3x2
    page = (out / "index.html").read_text()
    probe = ('<pre id="probe"></pre><script>window.addEventListener("load", () => {'
             'document.getElementById("probe").textContent = JSON.stringify({'
             'images: Array.from(document.images).filter(i => i.getAttribute("src")).map(i => ({'
             'src: i.getAttribute("src"), w: i.naturalWidth})),'
             'sortable: document.querySelectorAll("table.sortable th").length,'
             'page: document.documentElement.scrollWidth, window: window.innerWidth,'
             'table: document.getElementById("timings").scrollWidth,'
             'box: document.getElementById("timings").parentElement.clientWidth,'
             'scrolls: getComputedStyle(document.getElementById("timings").parentElement).overflowX,'
             'wipe: getComputedStyle(document.getElementById("wipe-over")).clipPath});});</script>')
    (out / "check.html").write_text(page.replace("</body>", probe + "</body>"))
    assert CHROMIUM, "chromium not found: `apt-get install chromium` (.ci/run installs it)"
    dom = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
                          "--disable-background-networking", "--disable-component-update",
                          "--disable-sync", "--no-first-run", f"--user-data-dir={tmp_path / 'p'}",
                          "--window-size=640,600",
                          "--virtual-time-budget=5000", "--dump-dom", (out / "check.html").as_uri()],
                         capture_output=True, text=True, timeout=120).stdout
    found = re.search(r'<pre id="probe">(.*?)</pre>', dom, re.S)
    assert found, dom[-2000:]
    data = json.loads(found.group(1).replace("&quot;", '"').replace("&amp;", "&"))
    grid = [i for i in data["images"] if i["src"].startswith("previews/")]
    assert len(grid) >= 12 and all(i["w"] > 0 for i in data["images"]), data["images"]
    assert data["sortable"] > 5 and "inset" in data["wipe"]
    # the timing table is wider than a 640 px window, and scrolls inside its box instead of
    # running the page past the window (its FLIP and verdict columns out of reach)
    assert data["table"] > data["box"] and data["scrolls"] == "auto", data
    assert data["page"] <= data["window"], data
    (out / "check.html").unlink()


def test_a_user_glsl_pass_varies_by_its_uniform(small_stage, tmp_path):
    out = tmp_path / "out"
    result = _cli("sweep", str(small_stage), "-o", str(out), "--res", RES, "-p",
                  str(REPO / "pipelines" / "examples" / "vignette.yaml"),
                  "--vary", "vignette.strength=0,0.9", "--sheet", "beauty,vignette")
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "sweep.json").read_text())
    dark, light = (_pixels(out / v["folder"] / "vignette.exr") for v in summary["variants"][::-1])
    corner = (slice(0, 4), slice(0, 4))
    assert dark[corner].mean() < 0.5 * light[corner].mean()


def test_the_index_and_sheet_are_not_written_through_links_planted_in_the_folder(tmp_path):
    """The sweep's own files go under the partial names every output gets: links planted where
    fixed temporary names used to be written are neither followed nor left in the way."""
    out = tmp_path / "out"
    out.mkdir()
    outside = {name: tmp_path / f"victim_{name}" for name in ("html", "png")}
    for victim in outside.values():
        victim.write_text("untouched")
    (out / ".index.html.partial").symlink_to(outside["html"])
    (out / ".contact_sheet.partial.png").symlink_to(outside["png"])
    result = _cli("sweep", str(DEFAULT_SCENE), "-o", str(out), "--res", "16x16", "-p", "deferred_basic",
                  "--vary", "tonemap.exposure=0,1", "--score", "none")
    assert result.returncode == 0, result.stderr
    assert all(v.read_text() == "untouched" for v in outside.values())
    assert (out / "index.html").is_file() and (out / "contact_sheet.png").is_file()
    assert not [p for p in out.glob(".*partial-*")]


@pytest.mark.parametrize("vary, message", [
    ("ssao.radius=0.5,-1", "variant ssao.radius=-1: --set ssao.radius=-1: input should be greater than 0"),
    ("ssao.raduis=1,2", "variant ssao.raduis=1: --set ssao.raduis=1: unknown key for pass ssao"),
    ("nosuch.key=1,2", "variant nosuch.key=1: --set nosuch.key=1: 'nosuch' is neither a pass"),
    ("camera=/World/Camera,/Nope", "variant camera=/Nope: --camera /Nope: no UsdGeomCamera"),
    ("res=64x36,0x1", "variant res=0x1: --res 0x1: each side must be"),
    ("complexity=low,extreme", "variant complexity=extreme: --complexity extreme: expected one of"),
])
def test_a_bad_value_is_exit_2_naming_the_variant_before_any_render(tmp_path, vary, message):
    out = tmp_path / "out"
    result = _cli("sweep", str(DEFAULT_SCENE), "-o", str(out), "--res", RES, "--vary", vary)
    lines = [x for x in result.stderr.splitlines() if x.strip()]
    assert result.returncode == 2 and len(lines) == 1 and message in lines[0], result.stderr
    assert not list(out.rglob("*.exr")) if out.exists() else True


def test_many_variants_need_yes_and_too_many_are_refused(tmp_path):
    values = ",".join(str(0.1 + i / 100) for i in range(11))
    many = ["--vary", f"ssao.radius={values}", "--vary", f"bloom.intensity={values}"]  # 121 variants
    result = _cli("sweep", str(DEFAULT_SCENE), "-o", str(tmp_path / "a"), *many)
    assert result.returncode == 2 and "121 variants; pass --yes" in result.stderr
    huge = ",".join(str(i + 1) for i in range(101))
    result = _cli("sweep", str(DEFAULT_SCENE), "-o", str(tmp_path / "b"), "--yes",
                  "--vary", f"ssao.samples={huge}", "--vary", f"ssao.blur_radius={huge}")
    assert result.returncode == 2 and "more than the limit of 10,000" in result.stderr


def test_a_sweep_file_and_zip_and_a_compare_config_failing_the_run(small_stage, tmp_path):
    spec = tmp_path / "sweep.yaml"
    spec.write_text("vary:\n  tonemap.exposure: [0, 0, 2]\n  bloom.levels: [6, 6, 6]\nzip: true\n"
                    "sheet: [beauty]\n")
    thresholds = tmp_path / "t.yaml"
    thresholds.write_text('"*": {flip: off}\n')
    out = tmp_path / "out"
    result = _cli("sweep", str(small_stage), "-o", str(out), "--res", RES, "--sweep", str(spec),
                  "--compare-config", str(thresholds))
    summary = json.loads((out / "sweep.json").read_text())
    assert len(summary["variants"]) == 3 and summary["zip"]
    assert [v["compare"]["status"] for v in summary["variants"]] == ["pass", "pass", "fail"]
    assert result.returncode == 2  # a variant left the baseline's tolerance


@pytest.mark.parametrize("how", ["workers", "dask"])
def test_workers_and_dask_give_the_serial_sweep_pixels(sweep_3x2, small_stage, tmp_path, how, request):
    """--workers 2 and --scheduler: the same variants, each process opening the stage once."""
    serial, serial_summary, _ = sweep_3x2
    out = tmp_path / how
    spread = ["--workers", "2"] if how == "workers" else \
        ["--scheduler", request.getfixturevalue("dask_cluster").scheduler_address]
    result = _cli("sweep", str(small_stage), "-o", str(out), "--res", RES, *VARY, *spread)
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "sweep.json").read_text())
    assert [v["name"] for v in summary["variants"]] == [v["name"] for v in serial_summary["variants"]]
    session = summary["session"]
    assert 1 <= session["gl_contexts"] <= 2 and session["stage_opens"] == session["gl_contexts"]
    for v in summary["variants"]:
        for path in sorted((serial / v["folder"]).glob("*.exr")) + [serial / v["folder"] / "beauty.png"]:
            np.testing.assert_array_equal(_pixels(out / v["folder"] / path.name), _pixels(path),
                                          err_msg=f"{v['name']}/{path.name}")
        assert v["compare"]["flip"] == next(s["compare"]["flip"] for s in serial_summary["variants"]
                                            if s["name"] == v["name"])


def test_bad_sweep_workers_are_exit_2(tmp_path):
    for args, message in ((["--workers", "0"], "--workers 0: expected 1 to"),
                          (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "choose local"),
                          (["--scheduler", "nonsense"], "--scheduler nonsense: expected a Dask")):
        result = _cli("sweep", str(DEFAULT_SCENE), "-o", str(tmp_path / "o"), "--res", RES, *VARY, *args)
        assert result.returncode == 2 and message in result.stderr, result.stderr
        assert not (tmp_path / "o").exists()
