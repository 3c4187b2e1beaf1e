"""The same input gives byte-identical EXR and PNG files (CI caches and content hashes rely on
it): no wall-clock time is written, and SOURCE_DATE_EPOCH sets the one that is."""

import time

import OpenImageIO as oiio
import pytest
from helpers.stages import DEFAULT_SCENE
from typer.testing import CliRunner

from usdrender.cli import app

pytestmark = pytest.mark.gl


def _images(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.suffix in (".exr", ".png")}


def _render_twice(render_to):
    first, _ = render_to(DEFAULT_SCENE, resolution="24x16", pipeline="deferred_basic")
    time.sleep(1.1)  # OpenImageIO's own DateTime has whole seconds
    second, _ = render_to(DEFAULT_SCENE, resolution="24x16", pipeline="deferred_basic")
    return _images(first), _images(second), first


@pytest.mark.parametrize("epoch, stamp", [(None, None), ("1700000000", "2023:11:14 22:13:20")])
def test_same_input_same_bytes(render_to, monkeypatch, epoch, stamp):
    if epoch is None:
        monkeypatch.delenv("SOURCE_DATE_EPOCH", raising=False)
    else:
        monkeypatch.setenv("SOURCE_DATE_EPOCH", epoch)
    a, b, folder = _render_twice(render_to)
    assert {"beauty.exr", "beauty.png", "depth.exr", "normal.exr"} <= set(a)
    assert a.keys() == b.keys()
    assert [n for n in a if a[n] != b[n]] == []
    spec = oiio.ImageInput.open(str(folder / "beauty.exr")).spec()
    assert spec.getattribute("DateTime") == stamp


def test_a_malformed_source_date_epoch_is_bad_input(tmp_path):
    result = CliRunner().invoke(app, ["render", str(DEFAULT_SCENE), "-o", str(tmp_path / "o")],
                                env={"SOURCE_DATE_EPOCH": "yesterday"})
    assert result.exit_code == 2
    assert "SOURCE_DATE_EPOCH=yesterday: expected whole seconds since 1970-01-01 UTC" in result.output
    assert not (tmp_path / "o").exists()
