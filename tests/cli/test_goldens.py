"""Our image tests on `usdrender compare`: fresh renders of the golden scenes against the
committed goldens (tests/golden, regenerated only by `make goldens`), and proof that the
thresholds catch real breakage while tolerating what differs between GL implementations."""

import shutil
import subprocess
import sys

import numpy as np
import pytest
from helpers.goldens import GOLDEN, PIPELINE, SCENES, THRESHOLDS, render_scene
from helpers.once import made_once
from helpers.stages import REPO

from usdrender.compare import compare
from usdrender.output.images import read_image, write_exr, write_png

pytestmark = pytest.mark.gl

DEFAULT = next(s for s in SCENES if s.name == "default")


def _rendered_once(tmp_path_factory, name, scene):
    """A golden scene rendered once per run for every worker (the tests copy what they break)."""
    def make(folder):
        with pytest.MonkeyPatch.context() as mp:
            mp.chdir(REPO)
            render_scene(scene, folder)

    return made_once(tmp_path_factory, name, make)


@pytest.fixture(scope="module")
def fresh_default(tmp_path_factory):
    return _rendered_once(tmp_path_factory, "golden_default", DEFAULT)


def test_goldens_are_small_and_complete():
    size = sum(p.stat().st_size for p in GOLDEN.rglob("*") if p.is_file())
    assert size < 300 * 1024
    for scene in SCENES:
        assert sorted(p.name for p in scene.folder.iterdir()) == sorted(scene.files)


@pytest.mark.parametrize("scene", SCENES, ids=[s.name for s in SCENES])
def test_fresh_render_matches_goldens(scene, tmp_path, monkeypatch, request):
    if scene is DEFAULT:  # the same render_scene call the breakage tests below start from
        out = request.getfixturevalue("fresh_default")
    else:
        monkeypatch.chdir(REPO)
        out = render_scene(scene, tmp_path / scene.name)
    summary = compare(scene.folder, out, THRESHOLDS, ignore_extra=True)
    compared = {r.name: r.status for r in summary.results if r.status != "skipped"}
    assert compared == dict.fromkeys(scene.files, "pass"), summary.line()
    assert summary.exit_code == 0


def _broken_copy(fresh, tmp_path, name, change):
    """A copy of the fresh render with one AOV changed the way a real bug would change it."""
    out = tmp_path / "broken"
    shutil.copytree(fresh, out)
    pixels, channels, _ = read_image(fresh / name)
    pixels = change(pixels)
    if name.endswith(".png"):
        write_png(out / name, np.clip(pixels, 0, 1))
    else:
        write_exr(out / name, pixels, channels, "float")
    return out


def _srgb_encode(rgba):
    rgb = np.clip(rgba[..., :3], 0, None) ** (1 / 2.2)
    return np.concatenate([rgb, rgba[..., 3:]], -1)


BREAKAGE = {
    "png flipped upside down": ("beauty.png", lambda p: p[::-1]),
    "png mirrored": ("beauty.png", lambda p: p[:, ::-1]),
    "png without the display encoding": ("beauty.png", lambda p: p ** 2.2),
    "png darker by 4 %": ("beauty.png", lambda p: p * 0.96),
    "png red and blue swapped": ("beauty.png", lambda p: p[..., ::-1]),
    "exr written display-encoded": ("beauty.exr", _srgb_encode),
    "exr one stop darker": ("beauty.exr", lambda p: p * np.array([0.5, 0.5, 0.5, 1], np.float32)),
    "depth one pixel off": ("depth.exr", lambda p: np.roll(p, 1, axis=0)),
    "normals flipped": ("normal.exr", lambda p: -p),
    "material channels swapped": ("material.exr", lambda p: p[..., ::-1]),
    "position in the wrong space": ("position.exr", lambda p: p + np.float32(0.05)),
}


@pytest.mark.parametrize("what", BREAKAGE)
def test_a_broken_image_fails(fresh_default, tmp_path, what):
    name, change = BREAKAGE[what]
    broken = _broken_copy(fresh_default, tmp_path, name, change)
    summary = compare(DEFAULT.folder, broken, THRESHOLDS, ignore_extra=True)
    status = {r.name: r.status for r in summary.results}
    assert status[name] == "fail", summary.line()
    assert summary.exit_code == 2
    assert all(s in ("pass", "skipped") for n, s in status.items() if n != name)


def test_differences_like_another_gl_implementation_pass(fresh_default, tmp_path):
    """What llvmpipe and a GPU driver may disagree on: rounding (one 8-bit code value, one
    half-float ulp, float noise) and a few silhouette pixels that rasterise the other way."""
    rng = np.random.default_rng(3)
    out = tmp_path / "other_gl"
    shutil.copytree(fresh_default, out)
    png, _, _ = read_image(out / "beauty.png")
    png = png + rng.choice([-1, 0, 1], png.shape[:2] + (1,), p=[0.025, 0.95, 0.025]) / 255
    depth = read_image(out / "depth.exr")[0][..., 0]
    edge = np.argwhere(np.abs(depth - np.roll(depth, 1, axis=1)) > 0.5)[:10]  # silhouettes
    assert len(edge) == 10
    for y, x in edge:  # the pixel takes its neighbour's colour, as if covered the other way
        png[y, x] = png[y, x - 1]
    write_png(out / "beauty.png", np.clip(png, 0, 1))
    for name in ("beauty.exr", "albedo.exr", "normal.exr", "depth.exr", "position.exr"):
        pixels, channels, spec = read_image(out / name)
        ulp = 2.0 ** -10 if str(spec.format) == "half" else 2.0 ** -20
        noisy = pixels * (1 + rng.uniform(-ulp, ulp, pixels.shape)).astype(np.float32)
        write_exr(out / name, noisy, channels, str(spec.format))
    summary = compare(DEFAULT.folder, out, THRESHOLDS, ignore_extra=True)
    assert summary.exit_code == 0, [(r.name, r.message) for r in summary.results]


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "usdrender", *args], capture_output=True, text=True,
                          timeout=300, cwd=REPO)


def test_render_compare_to(tmp_path):
    render = ["render", "scenes/default.usda", "-p", str(PIPELINE.relative_to(REPO)), "--res", "96x54",
              "--compare-config", str(THRESHOLDS)]
    ok = _cli(*render, "-o", str(tmp_path / "ok"), "--compare-to", str(DEFAULT.folder))
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "compared 7 AOVs: 7 pass (exit 0)" in ok.stdout
    approved = tmp_path / "approved"
    shutil.copytree(DEFAULT.folder, approved)
    write_png(approved / "beauty.png", read_image(DEFAULT.folder / "beauty.png")[0][::-1])
    bad = _cli(*render, "-o", str(tmp_path / "bad"), "--compare-to", str(approved))
    assert bad.returncode == 2 and "FAIL beauty.png" in bad.stdout
    assert (tmp_path / "bad" / "beauty.png").is_file()  # the render itself is kept for inspection


@pytest.mark.parametrize("extra, code, message", [
    (["--compare-to", "nowhere"], 4, "--compare-to nowhere: no such folder"),
    (["--compare-to", "tests/golden/scenes"], 3, "no EXR or PNG images in this folder"),
    (["--compare-to", "tests/golden/default", "--compare-config", "tests/golden/pipeline.yaml"], 4,
     "tests/golden/pipeline.yaml:4: version: expected a mapping"),
])
def test_render_compare_to_bad_input_fails_before_rendering(tmp_path, extra, code, message):
    result = _cli("render", "scenes/default.usda", "--res", "32x18", "-o", str(tmp_path / "out"), *extra)
    assert result.returncode == code
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and message in lines[0], result.stderr
    assert not (tmp_path / "out").exists()


@pytest.fixture(scope="module")
def fresh_320(tmp_path_factory):
    """The default golden scene at 320 x 180: 100 pixels are 0.17 % of it, under failpercent."""
    from dataclasses import replace

    return _rendered_once(tmp_path_factory, "golden_default_320", replace(DEFAULT, resolution="320x180"))


def _patched(fresh, tmp_path, name, delta):
    pixels, channels, spec = read_image(fresh / name)
    pixels = pixels.copy()
    pixels[80:90, 150:160, :3] += delta  # a 10 x 10 patch, on the spheres
    out = tmp_path / "patched"
    shutil.copytree(fresh, out)
    if name.endswith(".png"):
        write_png(out / name, np.clip(pixels, 0, 1))
    else:
        write_exr(out / name, pixels, channels, str(spec.format))
    return out


@pytest.mark.parametrize("name, delta", [("albedo.exr", 0.5), ("beauty.png", 0.5), ("beauty.exr", 0.25),
                                         ("normal.exr", 0.05)])
def test_a_small_patch_fails_as_in_idiff(fresh_320, tmp_path, name, delta):
    patched = _patched(fresh_320, tmp_path, name, delta)
    summary = compare(fresh_320, patched)  # the defaults, no thresholds file
    result = next(r for r in summary.results if r.name == name)
    assert result.metrics.fail_percent < 1.0  # failpercent alone would pass it
    assert result.status == "fail" and "an area over fail" in result.message, result.message
    assert summary.exit_code == 2


def test_edges_rasterised_the_other_way_still_pass_at_320(fresh_320, tmp_path):
    """Every silhouette pixel of the display image (and the AOVs) takes its left neighbour's
    value, as if the other GL implementation covered it the other way: thin lines, no area."""
    out = tmp_path / "edges"
    shutil.copytree(fresh_320, out)
    depth = read_image(out / "depth.exr")[0][..., 0]
    edge = np.abs(depth - np.roll(depth, 1, axis=1)) > 0.5
    edge[:, 0] = False
    assert 100 < edge.sum() < 0.01 * edge.size
    for name in ("beauty.png", "beauty.exr", "albedo.exr", "normal.exr", "depth.exr", "position.exr"):
        pixels, channels, spec = read_image(out / name)
        pixels[edge] = np.roll(pixels, 1, axis=1)[edge]
        if name.endswith(".png"):
            write_png(out / name, pixels)
        else:
            write_exr(out / name, pixels, channels, str(spec.format))
    summary = compare(fresh_320, out)
    # every edge at once moves FLIP's mean over flip_warn on the colour images: warnings, no failure
    assert summary.exit_code <= 1, [(r.name, r.message) for r in summary.results]


def test_make_goldens_names_what_it_rewrote_and_fails_unless_accepted(tmp_path, monkeypatch, capsys):
    import helpers.goldens as goldens

    copy = tmp_path / "golden"
    shutil.copytree(GOLDEN, copy)
    monkeypatch.setattr(goldens, "GOLDEN", copy)
    monkeypatch.setattr(goldens, "REVIEW", tmp_path / "review")
    monkeypatch.setattr(goldens, "SCENES", [DEFAULT])  # one scene keeps the test short
    monkeypatch.chdir(REPO)
    assert goldens.main(["--accept"]) == 0  # bring the copy up to date with this code
    capsys.readouterr()
    before = {p: p.read_bytes() for p in copy.rglob("*") if p.is_file()}
    assert goldens.main([]) == 0  # a second run changes nothing, byte for byte
    assert "goldens unchanged." in capsys.readouterr().out
    assert {p: p.read_bytes() for p in copy.rglob("*") if p.is_file()} == before
    png = copy / "default" / "beauty.png"
    write_png(png, read_image(png)[0][::-1])  # a golden someone broke: rewritten, and said so
    (copy / "default" / "stale.exr").write_bytes(before[copy / "default" / "depth.exr"])
    assert goldens.main([]) == 1
    out = capsys.readouterr().out.replace(str(copy), "tests/golden")
    assert "default: 1 of 7 file(s) changed" in out
    assert "rewrote tests/golden/default/beauty.png (pixels changed: max" in out
    assert "removed tests/golden/default/stale.exr (no longer a golden)" in out
    assert "2 golden file(s) rewritten" in out and "make goldens ACCEPT=1" in out
    assert png.read_bytes() == before[png]
