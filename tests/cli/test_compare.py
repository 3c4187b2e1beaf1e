"""`usdrender compare` on synthetic images: verdicts, exit codes, metrics against OpenImageIO's
own comparison, FLIP on RGB only, thresholds YAML, bad input, JUnit."""

import json
import xml.etree.ElementTree as ET

import numpy as np
import OpenImageIO as oiio
import pytest
from helpers.cli import invoke
from helpers.synthetic import H, W, gradient, write_set

from usdrender.compare import compare
from usdrender.output.images import write_exr, write_png


def run(*args):
    return invoke(*args)


@pytest.fixture
def ref(tmp_path):
    return write_set(tmp_path / "ref")


def as_json(result):
    assert result.stdout.strip(), result.stderr
    return json.loads(result.stdout)


def by_name(doc):
    return {r["name"]: r for r in doc["results"]}


def test_identical_folders_pass_with_exit_0(ref, tmp_path):
    test = write_set(tmp_path / "test")
    result = run("compare", str(ref), str(test), "--json")
    assert result.returncode == 0, result.stderr
    doc = as_json(result)
    assert doc["exit_code"] == 0 and doc["counts"]["pass"] == 4 and len(doc["results"]) == 4
    png = by_name(doc)["beauty.png"]
    assert png["metrics"]["max_abs"] == 0 and png["metrics"]["psnr"] is None  # equal: PSNR = inf
    assert png["metrics"]["flip_mean"] == 0 and png["metrics"]["flip_mode"] == "ldr"
    assert by_name(doc)["beauty.exr"]["metrics"]["flip_mode"] == "hdr"
    # depth and normals are data: compared numerically, never perceptually
    assert by_name(doc)["depth.exr"]["metrics"]["flip_mean"] is None
    assert by_name(doc)["normal.exr"]["kind"] == "data"


@pytest.mark.parametrize("change", ["flip", "shift", "darken", "colour_space"])
def test_broken_display_image_fails_with_exit_2(ref, tmp_path, change):
    rgb = gradient()
    broken = {"flip": rgb[::-1], "shift": np.roll(rgb, 2, axis=1), "darken": rgb * 0.9,
              "colour_space": rgb ** 2.2}[change]
    test = write_set(tmp_path / "test", png=broken)
    result = run("compare", str(ref), str(test), "--json")
    assert result.returncode == 2
    png = by_name(as_json(result))["beauty.png"]
    # the pixel errors decide: FLIP is not run, unless a score asks for it
    assert png["status"] == "fail" and png["metrics"]["flip_mean"] is None
    assert png["notes"] == ["FLIP not run: the pixel errors already fail the image"]
    scored = compare(ref / "beauty.png", test / "beauty.png", always_flip=True).results[0]
    assert scored.status == "fail" and scored.metrics.flip_mean > 0.02
    assert all(r["status"] == "pass" for r in as_json(result)["results"] if r["name"] != "beauty.png")


def test_warn_only_exits_1_and_warn_as_error_makes_it_2(ref, tmp_path):
    # 3 code values on 5 % of the pixels: over warn (0.008) on more than warnpercent, under fail
    png = gradient()
    png[: H // 10, : W // 2] += 3 / 255
    test = write_set(tmp_path / "test", png=np.clip(png, 0, 1))
    result = run("compare", str(ref), str(test))
    assert result.returncode == 1, result.stdout
    assert "WARN beauty.png" in result.stdout
    assert run("compare", str(ref), str(test), "--warn-as-error").returncode == 2


@pytest.mark.parametrize("where", ["test", "ref"])
def test_nan_and_inf_are_counted_and_fail(tmp_path, where):
    depth = 5.0 + gradient()[..., :1]
    bad = depth.copy()
    bad[0, :3] = np.nan
    bad[1, :2] = np.inf
    a = write_set(tmp_path / "a", depth=bad if where == "ref" else None)
    b = write_set(tmp_path / "b", depth=bad if where == "test" else None)
    result = run("compare", str(a), str(b), "--json")
    assert result.returncode == 2
    depth_result = by_name(as_json(result))["depth.exr"]
    nonfinite = depth_result["metrics"]["nonfinite"]
    assert nonfinite[f"nan_{where}"] == 3 and nonfinite[f"inf_{where}"] == 2
    assert depth_result["status"] == "fail" and "non-finite" in depth_result["message"]
    # the statistics stay finite: taken over the pixels that are finite in both
    assert depth_result["metrics"]["max_abs"] == 0


def test_nan_and_inf_in_both_identical_images_still_fail(tmp_path):
    depth = 5.0 + gradient()[..., :1]
    depth[3, 3] = np.nan
    depth[4, 4] = np.inf
    a, b = (write_set(tmp_path / n, depth=depth) for n in "ab")
    result = run("compare", str(a / "depth.exr"), str(b / "depth.exr"), "--report", str(tmp_path / "r"))
    assert result.returncode == 2
    assert "non-finite pixels: reference 1 NaN, 1 Inf; test 1 NaN, 1 Inf" in result.stdout
    assert result.stderr == ""  # no numpy warnings about inf - inf


def test_metrics_agree_with_openimageio_compare(tmp_path):
    rng = np.random.default_rng(7)
    a = rng.uniform(0, 1, (H, W, 3)).astype(np.float32)
    b = (a + rng.normal(0, 0.05, a.shape)).astype(np.float32)
    write_exr(tmp_path / "a.exr", a, ("R", "G", "B"), "float")
    write_exr(tmp_path / "b.exr", b, ("R", "G", "B"), "float")
    (r,) = compare(tmp_path / "a.exr", tmp_path / "b.exr").results
    stats = oiio.ImageBufAlgo.compare(oiio.ImageBuf(str(tmp_path / "a.exr")),
                                      oiio.ImageBuf(str(tmp_path / "b.exr")), 0.02, 0.005)
    m = r.metrics
    assert m.mean_abs == pytest.approx(stats.meanerror, rel=1e-5)
    assert m.rms == pytest.approx(stats.rms_error, rel=1e-5)
    assert m.psnr == pytest.approx(stats.PSNR, rel=1e-3)
    assert m.max_abs == pytest.approx(stats.maxerror, rel=1e-6)
    # idiff counts a pixel once when any channel is over (absolute errors, relative: false)
    r2 = compare(tmp_path / "a.exr", tmp_path / "b.exr", config=_cfg(tmp_path, "'*': {relative: false}"))
    assert r2.results[0].metrics.fail_pixels == stats.nfail
    assert r2.results[0].metrics.warn_pixels == stats.nwarn
    for c in "BGR":  # channels by name even though EXR stores them sorted
        k = "RGB".index(c)
        assert m.per_channel[c]["max_abs"] == pytest.approx(np.abs(b[..., k] - a[..., k]).max(), rel=1e-6)


def test_flip_sees_rgb_only_and_matches_the_reference_implementation(tmp_path):
    import flip_evaluator as flip

    rgb = gradient() * 2.0
    rgb2 = rgb.copy()
    rgb2[5:10, 5:15] *= 1.5
    alpha_a, alpha_b = np.ones((H, W, 1), np.float32), np.zeros((H, W, 1), np.float32)
    write_exr(tmp_path / "a.exr", np.concatenate([rgb, alpha_a], -1), ("R", "G", "B", "A"), "float")
    write_exr(tmp_path / "b.exr", np.concatenate([rgb2, alpha_b], -1), ("R", "G", "B", "A"), "float")
    (r,) = compare(tmp_path / "a.exr", tmp_path / "b.exr", always_flip=True).results
    _, expected, _ = flip.evaluate(np.ascontiguousarray(rgb), np.ascontiguousarray(rgb2), "HDR")
    assert r.metrics.flip_mean == pytest.approx(expected, rel=1e-6) and expected > 0.01
    assert r.metrics.per_channel["A"]["max_abs"] == 1.0  # alpha is compared numerically


def test_black_hdr_reference_does_not_kill_the_process(tmp_path):
    # FLIP's automatic exposure range calls exit() for a black reference; we give it a fixed one
    black = np.zeros((H, W, 3), np.float32)
    lit = black.copy()
    lit[4:8, 4:8] = 2.0
    write_exr(tmp_path / "a.exr", black, ("R", "G", "B"), "half")
    write_exr(tmp_path / "b.exr", lit, ("R", "G", "B"), "half")
    loose = _cfg(tmp_path, "'*': {fail: 100, warn: 100}")  # the pixels pass: FLIP decides
    result = run("compare", str(tmp_path / "a.exr"), str(tmp_path / "b.exr"), "--json",
                 "--config", str(loose))
    assert result.returncode == 2
    assert as_json(result)["results"][0]["metrics"]["flip_mean"] > 0.05
    assert run("compare", str(tmp_path / "a.exr"), str(tmp_path / "a.exr")).returncode == 0


def _cfg(tmp_path, text, name="thresholds.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_thresholds_per_pattern(ref, tmp_path):
    # depth off by 0.015 (under 3e-3 relative): a warning by default, a failure under max_abs
    # 1e-4, a pass once warnpercent allows it
    test = write_set(tmp_path / "test", depth=5.015 + gradient()[..., :1])
    assert run("compare", str(ref), str(test)).returncode == 1
    strict = _cfg(tmp_path, "depth*: {max_abs: 1.0e-4}\n")
    result = run("compare", str(ref), str(test), "--config", str(strict), "--json")
    assert result.returncode == 2
    assert "max_abs 0.015 > 0.0001" in by_name(as_json(result))["depth.exr"]["message"]
    loose = _cfg(tmp_path, "'*': {warnpercent: 100}\nbeauty.png: {flip_mean: 0.5}\n"
                 "normal.exr: {flip: hdr}\nbeauty.exr: {flip: ldr}\n", "loose.yaml")
    doc = as_json(run("compare", str(ref), str(test), "--config", str(loose), "--json"))
    assert doc["exit_code"] == 0
    assert by_name(doc)["beauty.png"]["thresholds"]["flip_mean"] == 0.5
    assert by_name(doc)["depth.exr"]["thresholds"]["warnpercent"] == 100
    assert by_name(doc)["beauty.exr"]["metrics"]["flip_mode"] == "ldr"
    # FLIP asked for on normals: said, not silently dropped
    assert by_name(doc)["normal.exr"]["message"] == "flip: hdr ignored, the image has no R, G, B channels"


@pytest.mark.parametrize("text, message", [
    ("depth*:\n  max_abs: 1e-4\n  fial: 1\n", "thresholds.yaml:3: depth*.fial: unknown key (keys: fail,"),
    ("beauty.png: {flip_mean: lots}\n", "thresholds.yaml:1: beauty.png.flip_mean: input should be a valid"),
    ("'*':\n  failpercent: 120\n", "thresholds.yaml:2: *.failpercent: input should be less than or equal"),
    ("depth*: 3\n", "thresholds.yaml:1: depth*: expected a mapping"),
    ("depth*: {fail: [1\n", "thresholds.yaml:2: invalid YAML"),
    ("- depth\n", "thresholds.yaml: a thresholds file maps AOV name patterns"),
])
def test_bad_thresholds_file_is_one_line_exit_4(ref, tmp_path, text, message):
    result = run("compare", str(ref), str(ref), "--config", str(_cfg(tmp_path, text)))
    assert result.returncode == 4
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and message in lines[0], result.stderr
    assert "Traceback" not in result.stderr


def test_different_resolution_and_missing_channel_exit_3(ref, tmp_path):
    test = write_set(tmp_path / "test", png=gradient()[:, :-2])
    write_exr(test / "beauty.exr", np.ones((H, W, 3), np.float32), ("R", "G", "B"), "float")
    result = run("compare", str(ref), str(test), "--json")
    assert result.returncode == 3
    doc = by_name(as_json(result))
    assert doc["beauty.png"]["status"] == "mismatch"
    assert doc["beauty.png"]["message"] == "resolution 32x24 in the reference, 30x24 in the test"
    # another renderer's RGB against an RGBA reference: the colour channels, with a note
    assert doc["beauty.exr"]["notes"][0] == "only the reference has an alpha channel: compared R, G, B"
    assert doc["beauty.exr"]["channels"] == ["R", "G", "B"] and doc["beauty.exr"]["status"] == "fail"
    assert doc["depth.exr"]["status"] == "pass"
    assert as_json(result)["results"][0]["status"] == "mismatch"  # worst first


def test_missing_and_unmatched_files_and_frame_numbers(tmp_path):
    for side, frames in (("a", (1, 2, 3)), ("b", (1, 2, 4))):
        (tmp_path / side / "shot").mkdir(parents=True)
        for f in frames:
            write_png(tmp_path / side / "shot" / f"beauty.{f:04d}.png", gradient())
    doc = as_json(run("compare", str(tmp_path / "a"), str(tmp_path / "b"), "--json"))
    assert doc["exit_code"] == 3
    status = {r["name"]: r["status"] for r in doc["results"]}
    assert status == {"shot/beauty.0001.png": "pass", "shot/beauty.0002.png": "pass",
                      "shot/beauty.0003.png": "missing", "shot/beauty.0004.png": "unmatched"}
    (tmp_path / "b" / "shot" / "beauty.0004.png").unlink()
    write_png(tmp_path / "b" / "shot" / "beauty.0003.png", gradient())
    write_png(tmp_path / "b" / "extra.png", gradient())
    assert run("compare", str(tmp_path / "a"), str(tmp_path / "b")).returncode == 3
    assert run("compare", str(tmp_path / "a"), str(tmp_path / "b"), "--ignore-extra").returncode == 0


def test_file_against_folder_uses_the_same_name(ref, tmp_path):
    test = write_set(tmp_path / "test")
    assert run("compare", str(ref / "depth.exr"), str(test)).returncode == 0
    assert run("compare", str(ref / "depth.exr"), str(tmp_path)).returncode == 3  # no depth.exr there


@pytest.mark.parametrize("setup, code, message", [
    ("empty", 3, "no EXR or PNG images in this folder"),
    ("garbage", 4, "garbage.exr: cannot read image"),
    ("truncated", 4, "beauty.png: cannot read image"),
    ("nonexistent", 4, "does not exist"),
])
def test_bad_input_is_one_line_with_its_exit_code(ref, tmp_path, setup, code, message):
    test = tmp_path / "test"
    if setup == "empty":
        (test / "sub").mkdir(parents=True)
        (test / "notes.txt").write_text("no images here")
    elif setup == "garbage":
        test.mkdir()
        (test / "garbage.exr").write_bytes(b"not an exr at all")
        ref = test / "garbage.exr"
    elif setup == "truncated":
        write_set(test)
        data = (test / "beauty.png").read_bytes()
        (test / "beauty.png").write_bytes(data[: len(data) // 2])
    result = run("compare", str(ref), str(test))
    assert result.returncode == code, result.stdout + result.stderr
    assert "Traceback" not in result.stderr
    if setup == "truncated":  # one AOV unreadable: listed with the others, the run exits 4
        assert f"UNREADABLE beauty.png: {test / 'beauty.png'}: cannot read image" in result.stdout
        assert "PASS depth.exr" in result.stdout
    elif setup == "garbage":
        assert f"UNREADABLE garbage.exr: {ref}: cannot read image (" in result.stdout
    else:
        lines = [line for line in result.stderr.splitlines() if line.strip()]
        assert len(lines) == 1 and message in lines[0], result.stderr


def test_unwritable_report_or_junit_is_exit_4_before_comparing(ref, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    for flag, target in (("--report", blocker / "report"), ("--junit", blocker / "sub" / "j.xml")):
        result = run("compare", str(ref), str(ref), flag, str(target))
        assert result.returncode == 4 and "exists and is not a folder" in result.stderr
        assert result.stdout == ""  # nothing compared, nothing printed
    assert blocker.read_text() == "not a folder"


def test_debug_shows_the_traceback(tmp_path):
    for args in (["--debug", "compare", str(tmp_path / "nope"), str(tmp_path)],
                 ["compare", str(tmp_path / "nope"), str(tmp_path), "--debug"]):
        result = run(*args)
        assert result.returncode == 4 and "Traceback" in result.stderr
    assert run("compare", "--help").returncode == 0


def test_junit_lists_every_aov(ref, tmp_path):
    test = write_set(tmp_path / "test", png=gradient()[::-1])
    (test / "normal.exr").unlink()
    write_png(test / "extra.png", gradient())
    junit = tmp_path / "ci" / "junit.xml"
    result = run("compare", str(ref), str(test), "--junit", str(junit), "--json")
    assert result.returncode == 3
    root = ET.parse(junit).getroot()
    assert root.tag == "testsuites"
    (suite,) = root.findall("testsuite")
    cases = {c.get("name"): c for c in suite.findall("testcase")}
    assert set(cases) == {r["name"] for r in as_json(result)["results"]}
    assert cases["beauty.png"].find("failure") is not None
    assert cases["normal.exr"].find("skipped") is not None and cases["extra.png"].find("skipped") is not None
    assert cases["depth.exr"].find("failure") is None and cases["depth.exr"].find("skipped") is None
    assert (suite.get("tests"), suite.get("failures"), suite.get("skipped"), suite.get("errors")) == \
        ("5", "1", "2", "0")
    assert [p.name for p in junit.parent.iterdir()] == ["junit.xml"]  # no temporary left behind


def test_idiff_keys_and_whole_image_bounds(tmp_path):
    # one pixel off by 0.5, 2 % of the pixels off by 0.01, the rest equal
    a = gradient()
    b = a.copy()
    b[0, 0] += 0.5
    b.reshape(-1, 3)[1 : 1 + H * W // 50] += 0.01
    write_exr(tmp_path / "a.exr", a, ("R", "G", "B"), "float")
    write_exr(tmp_path / "b.exr", b, ("R", "G", "B"), "float")

    def verdict(text):
        (r,) = compare(tmp_path / "a.exr", tmp_path / "b.exr", _cfg(tmp_path, f"'*': {{{text}}}")).results
        return r.status, r.message

    base = "relative: false, flip: off, warnpercent: 100"
    assert verdict(f"{base}, fail: 0.1, failpercent: 0")[0] == "fail"  # the one pixel
    assert verdict(f"{base}, fail: 0.1, failpercent: 0.2") == ("pass", "within thresholds")
    assert verdict(f"{base}, fail: 0.005, failpercent: 2.5")[0] == "pass"
    assert verdict(f"{base}, fail: 0.005, failpercent: 1.5")[0] == "fail"
    assert verdict(f"{base}, fail: 1, hardfail: 0.4") == ("fail", "1 pixels over hardfail 0.4")
    assert verdict(f"{base}, fail: 1, max_abs: 0.4")[1] == "max_abs 0.5 > 0.4"
    assert verdict(f"{base}, fail: 1, rms: 0.01")[1] == "rms 0.0181 > 0.01"
    assert verdict(f"{base}, fail: 1, psnr: 60")[1].startswith("psnr ")
    assert verdict("relative: false, flip: off, fail: 1, warn: 0.005, warnpercent: 1")[0] == "warn"
