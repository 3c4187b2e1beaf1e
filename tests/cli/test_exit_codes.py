"""Every kind of bad input and the exit code it gets: 2 for render and info (compare: 4 for what
it cannot use, 2 only for images that differ); 1 is kept for our own bugs. One line on stderr,
never a traceback, nothing written."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest
from helpers.stages import DEFAULT_SCENE, small_lit_stage
from typer.testing import CliRunner

from usdrender.cli import app

pytestmark = pytest.mark.gl

GOOD = '''#usda 1.0
def Camera "Cam" {
    float focalLength = 50
    float horizontalAperture = 20
    float2 clippingRange = (1, 100)
    double3 xformOp:translate = (0, 0, 10)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Cube "Box" {
}
'''

MISSING_LUT_CONFIG = textwrap.dedent('''\
    ocio_profile_version: 1
    roles: {default: lin, scene_linear: lin}
    displays:
      sRGB:
        - !<View> {name: Film, colorspace: film}
    colorspaces:
      - !<ColorSpace> {name: lin}
      - !<ColorSpace>
        name: film
        from_reference: !<FileTransform> {src: missing.spi1d, interpolation: linear}
    ''')


def _file(folder: Path, name: str, content: str | bytes) -> Path:
    path = folder / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    return path


def _with_sublayer(folder):
    bad = _file(folder, "b.usda", b'#usda 1.0\ndef Cube "\xff" {\n}\n')
    return _file(folder, "top.usda", f'#usda 1.0\n(\n    subLayers = [@{bad}@]\n)\ndef Cube "C" {{\n}}\n')


def _camera(folder, old, new):
    return _file(folder, "cam.usda", GOOD.replace(old, new))


# kind of bad input -> (args made from a scratch folder, environment, exit code, message)
CASES = {
    "stage missing": (lambda d: ["render", d / "nope.usda"], {}, 2, "nope.usda: no such stage file"),
    "stage not UTF-8": (lambda d: ["render", _file(d, "s.usda", GOOD.encode().replace(
        b'"Box"', b'"B\xffx"'))], {}, 2, "s.usda: cannot open stage (not UTF-8 text at line 9, column 12"),
    "info: stage not UTF-8": (lambda d: ["info", _file(d, "s.usda", b'#usda 1.0\n(\n doc = "\xfe"\n)\n')],
                              {}, 2, "s.usda: cannot open stage (not UTF-8 text at line 3"),
    "stage path not UTF-8": (lambda d: ["render", Path(str(d) + "/caf\udce9.usda")], {}, 2,
                             "not a UTF-8 path"),
    "sublayer not UTF-8 (--strict)": (lambda d: ["render", _with_sublayer(d), "--strict"], {}, 2,
                                      "--strict: composition: a composition error whose text is not UTF-8"),
    "stage corrupt crate": (lambda d: ["render", _file(d, "s.usdc", b"PXR-USDC" + bytes(200))], {}, 2,
                            "s.usdc: cannot open stage ("),
    "stage unknown format": (lambda d: ["render", _file(d, "s.txt", "hello")], {}, 2,
                             "s.txt: cannot open stage (Cannot determine file format"),
    "focalLength 0 (a division by zero)": (lambda d: ["render", _camera(d, "focalLength = 50",
                                                                        "focalLength = 0")], {}, 2,
                                           "/Cam.focalLength: must be a positive, finite number"),
    "horizontalAperture 0": (lambda d: ["render", _camera(d, "horizontalAperture = 20",
                                                          "horizontalAperture = 0")], {}, 2,
                             "/Cam.horizontalAperture: must be a positive"),
    "clippingRange (0, 0)": (lambda d: ["render", _camera(d, "(1, 100)", "(0, 0)")], {}, 2,
                             "/Cam.clippingRange: near must be greater than 0"),
    "camera transform NaN": (lambda d: ["render", _camera(d, "(0, 0, 10)", "(nan, 0, 10)")], {}, 2,
                             "/Cam.xformOp:*: its world transform has NaN"),
    "pipeline nested too deep (a RecursionError)": (
        lambda d: ["render", DEFAULT_SCENE, "-p", _file(d, "p.yaml", "passes: " + "[" * 3000)], {}, 2,
        "p.yaml:1: YAML over a limit (nested deeper than 64 levels)"),
    "pipeline not UTF-8": (lambda d: ["render", DEFAULT_SCENE, "-p", _file(d, "p.yaml", b"version: \xff\n")],
                           {}, 2, "p.yaml:1:10: not UTF-8 text (byte 0xff)"),
    "pipeline float NaN": (lambda d: ["render", DEFAULT_SCENE, "--set", "tonemap.exposure=.nan"], {}, 2,
                           "--set tonemap.exposure=.nan: input should be a finite number"),
    "$OCIO missing": (lambda d: ["render", DEFAULT_SCENE], {"OCIO": "/nonexistent/config.ocio"}, 2,
                      "$OCIO /nonexistent/config.ocio: cannot load OCIO config"),
    "colour.config missing": (lambda d: ["render", DEFAULT_SCENE, "--set", "colour.config=/nope.ocio"],
                              {}, 2, "colour.config /nope.ocio: cannot load OCIO config"),
    "colour.config broken": (lambda d: ["render", DEFAULT_SCENE, "--set",
                                        f"colour.config={_file(d, 'c.ocio', 'roles: {x: [}')}"], {}, 2,
                             "cannot load OCIO config"),
    "colour.config names a missing LUT": (
        lambda d: ["render", DEFAULT_SCENE, "-p", "forward", "--set",
                   f"colour.config={_file(d, 'c.ocio', MISSING_LUT_CONFIG)}"],
        {}, 2, "colour: cannot build the display transform from"),
    "--purposes unknown": (lambda d: ["render", DEFAULT_SCENE, "--purposes", "xyz"], {}, 2,
                           "--purposes xyz: xyz is not a UsdGeom purpose"),
    "--time NaN": (lambda d: ["render", DEFAULT_SCENE, "--time", "nan"], {}, 2,
                   "--time nan: a time code must be a finite number"),
    "output path not UTF-8": (lambda d: ["render", DEFAULT_SCENE, "-o", Path(str(d) + "/o\udce9")], {}, 2,
                              "-o b'"),
    "compare: usage error": (lambda d: ["compare", d], {}, 4, None),
    "compare: unknown option": (lambda d: ["compare", d, d, "--fial", "1"], {}, 4, None),
    "compare: missing reference": (lambda d: ["compare", d / "nope", d], {}, 4, "reference does not exist"),
    "compare: thresholds duplicate key": (
        lambda d: ["compare", d, d, "--config", _file(d, "t.yaml", "a: {fail: 1}\na: {fail: 2}\n")], {}, 4,
        "t.yaml:2: invalid YAML (duplicate key 'a' (first at line 1))"),
}


@pytest.mark.parametrize("kind", CASES)
def test_bad_input_exit_code(tmp_path, kind):
    make, env, code, message = CASES[kind]
    scratch = tmp_path / "in"
    scratch.mkdir()
    args = [str(a) for a in make(scratch)]
    out = tmp_path / "out"
    if args[0] == "render":
        args += ["-o", str(out)] if "-o" not in args else []
        args += ["--res", "16x16"]
    result = CliRunner().invoke(app, args, env=env)
    assert result.exit_code == code, result.output
    assert "Traceback" not in result.output
    if message is not None:
        lines = [line for line in result.output.splitlines() if line.strip()]
        errors = [line for line in lines if not line.startswith("warning:")]
        assert len(errors) == 1 and message in errors[0], result.output
    assert not out.exists()


@pytest.mark.parametrize("pipeline", ["default", "quality"])
def test_a_one_pixel_image_renders(tmp_path, pipeline):
    """A 1 x N image still gives the bloom chain a level to read (without one: an IndexError,
    exit 1)."""
    result = CliRunner().invoke(app, ["render", str(small_lit_stage(tmp_path)), "-o", str(tmp_path / "o"),
                                      "--res", "1x1", "-p", pipeline])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "o" / "beauty.png").is_file()
