"""The HTML report in a real headless Chromium: every image loads at its AOV's resolution and
the counts on the page match the JSON; plus atomic writing and OCIO display of colour EXRs."""

import json
import re
import shutil
import subprocess
import sys
from html.parser import HTMLParser

import numpy as np
import pytest
from helpers.synthetic import H, W, gradient, write_set

from usdrender.compare import compare
from usdrender.compare.report import Views, write_report
from usdrender.output.colour import ColourManager, ColourSettings
from usdrender.output.images import read_image, write_png

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

# Appended to a copy of the page: after every image has loaded (or failed), list them.
PROBE = """<script>
window.addEventListener("load", () => {
  const imgs = [...document.images].map(i => ({src: i.getAttribute("src"), w: i.naturalWidth,
                                                h: i.naturalHeight}));
  const pre = document.createElement("pre");
  pre.id = "probe";
  pre.textContent = JSON.stringify(imgs);
  document.body.appendChild(pre);
});
</script>"""


def mixed_case(tmp_path):
    """A reference and a test with one AOV of every status the page can show."""
    ref = write_set(tmp_path / "ref")
    depth = 5.0 + gradient()[..., :1]
    depth[2:4, 2:6] = np.nan
    test = write_set(tmp_path / "test", png=gradient()[::-1], depth=depth)
    (test / "normal.exr").unlink()  # missing
    write_png(test / "extra.png", gradient())  # unmatched
    write_png(ref / "small.png", gradient())
    write_png(test / "small.png", gradient()[:, : W // 2])  # mismatch
    return ref, test


class _Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.counts, self.sections, self.images, self._count = {}, {}, [], None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "td" and "data-count" in a:
            self._count = a["data-count"]
        if tag == "section" and "data-status" in a:
            self.sections[a["data-name"]] = a["data-status"]
        if tag == "img":
            self.images.append(a["src"])

    def handle_data(self, data):
        if self._count:
            self.counts[self._count] = int(data)
            self._count = None


def test_report_in_headless_chromium(tmp_path):
    ref, test = mixed_case(tmp_path)
    report = tmp_path / "report"
    result = subprocess.run([sys.executable, "-m", "usdrender", "compare", str(ref), str(test),
                             "--report", str(report), "--json"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 3, result.stderr
    doc = json.loads(result.stdout)
    page = (report / "index.html").read_text()
    # a broken image of our own proves the probe can see one
    (report / "check.html").write_text(page.replace("</body>", '<img src="no-such.png">' + PROBE + "</body>"))
    profile = tmp_path / "chromium-profile"
    assert CHROMIUM, "chromium not found: `apt-get install chromium` (.ci/run installs it)"
    dom = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
                          "--disable-background-networking", "--disable-component-update", "--disable-sync",
                          "--no-first-run", f"--user-data-dir={profile}", "--virtual-time-budget=5000",
                          "--dump-dom", (report / "check.html").as_uri()],
                         capture_output=True, text=True, timeout=120).stdout
    probe = re.search(r'<pre id="probe">(.*?)</pre>', dom, re.S)
    assert probe, dom[-2000:]
    images = json.loads(probe.group(1).replace("&quot;", '"').replace("&amp;", "&"))
    assert images[-1] == {"src": "no-such.png", "w": 0, "h": 0}
    images = images[:-1]

    parsed = _Page()
    parsed.feed(page)
    assert [i["src"] for i in images] == parsed.images
    results = {r["name"]: r for r in doc["results"]}
    # reference, test and heat map for each measured pair; reference and test for the mismatch
    assert len(images) == 3 * sum(r["metrics"] is not None for r in doc["results"]) + 2
    for img in images:
        assert img["w"] > 0 and img["h"] > 0, img
        name = re.sub(r"^\d{3}_", "", img["src"]).rsplit(".", 2)[0]
        expect = (W // 2, H) if name == "small.png" and ".test." in img["src"] else (W, H)
        assert (img["w"], img["h"]) == expect, img
    assert parsed.counts == doc["counts"]
    assert parsed.sections == {n: r["status"] for n, r in results.items()}
    assert list(parsed.sections) == [r["name"] for r in doc["results"]]  # worst first
    assert doc["counts"] == {"pass": 1, "skipped": 0, "warn": 0, "fail": 2, "missing": 1, "unmatched": 1,
                             "mismatch": 1, "unreadable": 0}
    assert f'data-exit="{doc["exit_code"]}"' in page


def test_report_is_written_atomically_and_replaces_the_old_one(tmp_path, monkeypatch):
    ref, test = mixed_case(tmp_path)
    summary = compare(ref, test, keep_maps=True)
    report = tmp_path / "report"
    write_report(summary, report)
    before = {p.name: p.read_bytes() for p in report.iterdir()}
    assert "index.html" in before and ".usdrender-report" in before
    assert not [n for n in before if ".partial-" in n]  # no temporaries left

    import usdrender.compare.report as report_module

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(report_module, "_page", broken)
    with pytest.raises(OSError):
        write_report(summary, report)
    assert {p.name: p.read_bytes() for p in report.iterdir()} == before  # no half-written report


def test_a_report_inside_the_test_folder_is_not_taken_for_aovs(tmp_path):
    ref, test = write_set(tmp_path / "ref"), write_set(tmp_path / "test")
    summary = compare(ref, test, keep_maps=True)
    write_report(summary, test / "report")
    assert len(list((test / "report").glob("*.png"))) == 12
    again = compare(ref, test)
    assert again.exit_code == 0 and len(again.results) == 4


def test_colour_exrs_are_shown_through_the_renders_ocio_view(tmp_path):
    ref = write_set(tmp_path / "ref")
    (r,) = [x for x in compare(ref, ref, keep_maps=True).results if x.name == "beauty.exr"]
    picture = Views(ColourSettings()).picture(r.ref_image, (0, 1))
    expected = ColourManager(ColourSettings(), tone_mapped=True).apply(r.ref_image.take(("R", "G", "B")))
    np.testing.assert_allclose(picture, np.clip(expected, 0, 1), atol=1e-6)
    # and the page's PNG is that picture, 8-bit
    report = tmp_path / "report"
    write_report(compare(ref, ref, keep_maps=True), report)
    (png,) = report.glob("*_beauty.exr.ref.png")
    pixels, _, _ = read_image(png)
    np.testing.assert_allclose(pixels, np.clip(expected, 0, 1), atol=0.5 / 255 + 1e-6)


def test_nonfinite_pixels_are_magenta_and_data_shares_one_scale(tmp_path):
    depth = 5.0 + gradient()[..., :1]
    test_depth = depth * 1.1
    test_depth[1, 2] = np.nan
    ref, test = write_set(tmp_path / "ref"), write_set(tmp_path / "test", depth=test_depth)
    (r,) = [x for x in compare(ref, test, keep_maps=True).results if x.name == "depth.exr"]
    views = Views(ColourSettings())
    lo, hi = float(depth.min()), float(depth.max())
    ref_pic, test_pic = (views.picture(im, (lo, hi)) for im in (r.ref_image, r.test_image))
    np.testing.assert_array_equal(test_pic[1, 2], [1, 0, 1])
    np.testing.assert_allclose(ref_pic[..., 0], (depth[..., 0] - lo) / (hi - lo), atol=1e-6)
    assert test_pic[0, 0, 0] > ref_pic[0, 0, 0]  # deeper reads brighter on the reference's scale
