"""Messages as the command line prints them: user text shown as typed (no rich markup or
emoji read from it), "not found" errors that list what exists, --strict errors that say the
render stopped, and output that is never cut short."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers.cli import invoke
from helpers.stages import ortho_camera, write_stage

# rich would turn the first into an emoji and read the second as a style (as a path: the
# folder ":smile:[red]x[" holding "red]...")
HOSTILE = ":smile:[red]x[/red]"

TEXTURED_QUAD = ortho_camera(20) + '''
def Scope "Looks" {
    def Material "M" {
        token outputs:surface.connect = </Looks/M/Surface.outputs:surface>
        def Shader "Surface" {
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor.connect = </Looks/M/Tex.outputs:rgb>
            token outputs:surface
        }
        def Shader "Tex" {
            uniform token info:id = "UsdUVTexture"
            asset inputs:file = @./TEXTURE@
            float3 outputs:rgb
        }
    }
}
def Mesh "Quad" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(-5, -5, 0), (5, -5, 0), (0, 5, 0)]
    rel material:binding = </Looks/M>
}
def SphereLight "Light" {
    float inputs:intensity = 10
    double3 xformOp:translate = (0, 0, 4)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
'''


def textured_stage(folder: Path, texture: str, name: str = "stage.usda") -> Path:
    """A lit triangle whose material reads ``texture`` (relative to the stage), which is
    missing: a bad-input warning naming it."""
    return write_stage(folder, TEXTURED_QUAD.replace("TEXTURE", texture), name=name)


# -- 1. user text is never markup or emoji ---------------------------------------------------------

def test_error_shows_a_stage_path_as_typed(tmp_path):
    stage = tmp_path / f"{HOSTILE}.usda"
    result = invoke("render", stage, "-o", tmp_path / "out")
    assert result.returncode == 2
    assert result.stderr.strip() == f"error: {stage}: no such stage file", result.stderr


def test_compare_shows_file_names_as_typed(tmp_path):
    """compare's verdict lines: the label is coloured, the file names are shown as typed."""
    import numpy as np
    import OpenImageIO as oiio

    for side in ("ref", "test"):
        (tmp_path / side).mkdir()
        image = oiio.ImageBuf(oiio.ImageSpec(4, 4, 3, "float"))
        image.set_pixels(oiio.ROI(), np.full((4, 4, 3), 0.5, np.float32))
        image.write(str(tmp_path / side / f"{HOSTILE.replace('/', '_')}.exr"))
    result = invoke("compare", tmp_path / "ref", tmp_path / "test")
    assert result.returncode == 0, result.stderr + result.stdout
    assert f"PASS {HOSTILE.replace('/', '_')}.exr" in result.stdout, result.stdout


def test_error_shows_a_flag_value_as_typed(tmp_path):
    stage = textured_stage(tmp_path, "t.png")
    result = invoke("render", stage, "-o", tmp_path / "out", "--frames", "1:a")
    assert result.returncode == 2
    assert "error: --frames 1:a: '1:a' is not a frame" in result.stderr, result.stderr


@pytest.mark.gl
def test_warnings_and_summary_show_user_text_as_typed(tmp_path):
    (tmp_path / HOSTILE).parent.mkdir()
    stage = textured_stage(tmp_path, f"{HOSTILE}.png", name=f"{HOSTILE}.usda")
    out = tmp_path / HOSTILE
    result = invoke("render", stage, "-o", out, "--res", "8x8", "-p", "forward")
    assert result.returncode == 0, result.stderr
    assert (f"warning: /Looks/M: texture ./{HOSTILE}.png for diffuseColor: no such file; its "
            "fallback is used") in result.stderr.splitlines(), result.stderr
    assert f" files to {out} (1 frame, 8x8;" in result.stderr
    assert "😄" not in result.stderr + result.stdout


# -- 2. "not found" lists what exists ------------------------------------------------------------

def _cameras(names: list[str]) -> str:
    return "".join(f'def Camera "{name}" {{\n}}\n' for name in names)


LOOKS = '''
def Xform "McUsd" (variantSets = ["look"]) {
    variantSet "look" = {
        "red" {
        }
        "blue" {
        }
    }
    def Camera "Camera" {
    }
    def Cube "Box" {
    }
}
def Scope "Render" {
    def RenderSettings "Final" {
        rel camera = </McUsd/Gone>
    }
}
'''


@pytest.mark.parametrize("args, message", [
    (["--camera", "/McUsd/Cam"],
     "--camera /McUsd/Cam: no UsdGeomCamera at that path (the stage has 1 camera: /McUsd/Camera)"),
    (["--camera", "Cam"],
     "--camera Cam: no camera of that name in the stage (the stage has 1 camera: /McUsd/Camera)"),
    (["--settings", "/Render/Nope"], "--settings /Render/Nope: no RenderSettings prim at that path "
                                     "(the stage has 1 RenderSettings prim: /Render/Final)"),
    (["--settings", "/Render/Final"], "/Render/Final.camera /McUsd/Gone: no UsdGeomCamera at that "
                                      "path (the stage has 1 camera: /McUsd/Camera)"),
    (["--variant", "/Nope:look=red"],
     "--variant /Nope:look=red: no prim at /Nope (variant sets are on 1 prim: /McUsd)"),
    (["--variant", "/McUsd:looks=red"],
     "--variant /McUsd:looks=red: /McUsd has no variant set 'looks' (sets: look)"),
    (["--variant", "/McUsd:look=green"],
     "--variant /McUsd:look=green: no variant 'green' (variants: blue, red)"),
])
def test_not_found_lists_what_the_stage_has(tmp_path, args, message):
    stage = write_stage(tmp_path, LOOKS)
    result = invoke("render", stage, "-o", tmp_path / "out", *args)
    assert result.returncode == 2
    assert result.stderr.splitlines() == [f"error: {message}"], result.stderr
    assert not (tmp_path / "out").exists()


def test_many_cameras_are_counted_and_a_few_listed(tmp_path):
    stage = write_stage(tmp_path, _cameras([f"Cam{i}" for i in range(7)]) + 'def Cube "Box" {\n}\n')
    result = invoke("render", stage, "-o", tmp_path / "out", "--camera", "/Cam")
    assert result.returncode == 2
    assert ("--camera /Cam: no UsdGeomCamera at that path (the stage has 7 cameras, the first 5: "
            "/Cam0, /Cam1, /Cam2, /Cam3, /Cam4)") in result.stderr, result.stderr


def test_a_stage_without_cameras_says_so(tmp_path):
    stage = write_stage(tmp_path, 'def Cube "Box" {\n}\n')
    result = invoke("render", stage, "-o", tmp_path / "out", "--camera", "Main")
    assert result.returncode == 2
    assert "--camera Main: no camera of that name in the stage (the stage has no cameras)" \
        in result.stderr, result.stderr


@pytest.mark.parametrize("args, message", [
    (["--set", "nosuch.radius=1"], "'nosuch' is neither a pass of this pipeline (gbuffer, "),
    (["--set", "ssao.bogus=1"], "unknown key for pass ssao (keys: method, radius"),
    (["--set", "aovs=[bogus]"], "no pass in this pipeline writes AOV 'bogus' (available: albedo"),
    (["--set", "colour.bogus=1"], "colour.bogus=1: unknown key (keys: config, display, view, "
                                  "working_space)"),
])
def test_unknown_pass_key_or_aov_lists_the_known_ones(tmp_path, args, message):
    stage = write_stage(tmp_path, LOOKS)
    result = invoke("render", stage, "-o", tmp_path / "out", *args)
    assert result.returncode == 2 and message in result.stderr, result.stderr


# -- 3. --strict: an error that stopped the render -----------------------------------------------

def test_strict_missing_texture_reads_as_an_error_that_stopped_the_render(tmp_path):
    stage = textured_stage(tmp_path, "nope.png")
    result = invoke("render", stage, "-o", tmp_path / "out", "--res", "8x8", "--strict")
    assert result.returncode == 2
    assert result.stderr.splitlines() == [
        "error: --strict: /Looks/M: texture ./nope.png for diffuseColor: no such file; the render "
        "stopped (without --strict: its fallback is used)"], result.stderr
    assert not (tmp_path / "out").exists()


def test_strict_counts_the_other_problems(tmp_path):
    body = TEXTURED_QUAD.replace("TEXTURE", "nope.png") + '''
def Mesh "Bad" {
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 9]
    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
}
'''
    result = invoke("render", write_stage(tmp_path, body), "-o", tmp_path / "out", "--strict")
    assert result.returncode == 2
    (line,) = [line for line in result.stderr.splitlines() if "--strict" in line]
    assert line.startswith("error: --strict: ") and " (and 1 more); the render stopped" in line
    assert "fallback is used" not in line.partition("without --strict")[0], line


# -- 4. camera values beyond float range -----------------------------------------------------------

def _camera_stage(folder: Path, focal: str = "50", clipping: str = "(1, 100)") -> Path:
    return write_stage(folder, f'''
def Camera "Cam" {{
    float focalLength = {focal}
    float horizontalAperture = 24
    float verticalAperture = 24
    float2 clippingRange = {clipping}
    double3 xformOp:translate = (0, 0, 5)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
def Cube "Box" {{
}}
''')


@pytest.mark.gl
@pytest.mark.parametrize("values, message", [
    ({"focal": "1e-38"}, "/Cam.focalLength: 1e-38 against apertures of 24 x 24 (as conformed to the "
                         "image) gives a field of view beyond float range: focalLength / aperture "
                         "must lie between 1e-30 and 1e+30"),
    ({"focal": "1e38"}, "/Cam.focalLength: 1e+38 against apertures of 24 x 24"),
    ({"clipping": "(1e-35, 1)"}, "/Cam.clippingRange: (1e-35, 1) is out of range"),
])
def test_camera_values_beyond_float_range_exit_2_naming_camera_and_attribute(tmp_path, values,
                                                                               message):
    import warnings

    stage = _camera_stage(tmp_path, **values)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # numpy's overflow would be exit 1
        result = invoke("render", stage, "-o", tmp_path / "out", "--res", "16x16", "-p", "forward")
    assert result.returncode == 2, result.stderr
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and errors[0].startswith(f"error: {message}"), result.stderr
    assert "RuntimeWarning" not in result.stderr and not (tmp_path / "out").exists()


# -- 5. output never cut short; help with meaningful metavars ----------------------------------------

def test_info_in_a_pipe_shows_a_long_dome_texture_path_whole(tmp_path):
    """CliRunner's stdout is not a terminal, as `usdrender info ... | cat`: the table is as wide
    as its longest row, whatever $COLUMNS says."""
    import numpy as np
    import OpenImageIO as oiio

    folder = tmp_path.joinpath(*[f"a_rather_long_folder_name_{i}" for i in range(6)])
    folder.mkdir(parents=True)
    texture = folder / "sky.exr"
    assert oiio.ImageBuf(np.ones((4, 8, 3), np.float32)).write(str(texture))
    stage = write_stage(tmp_path, f'def DomeLight "Sky" {{\n    asset inputs:texture:file = '
                                  f'@{texture}@\n}}\ndef Cube "Box" {{\n}}\n')
    result = invoke("info", stage, env={"COLUMNS": "60"})
    assert result.returncode == 0, result.stderr
    assert f"/Sky: {texture} (latlong, 8x4)" in result.stdout, result.stdout
    assert "…" not in result.stdout


def _commands():
    import typer.main

    from usdrender.cli import app

    def walk(command, path):
        yield path, command
        for name, sub in getattr(command, "commands", {}).items():
            yield from walk(sub, [*path, name])

    return list(walk(typer.main.get_command(app), []))


COMMANDS = _commands()


@pytest.mark.parametrize("path, command", COMMANDS,
                         ids=[" ".join(path) or "usdrender" for path, _ in COMMANDS])
def test_help_names_values_by_metavar_not_by_type(path, command):
    import re

    result = invoke(*path, "--help")
    assert result.returncode == 0, result.stderr
    assert not re.search(r"<[a-z][a-z \[\]]*>", result.stdout), result.stdout  # <str>, <list[str]>
    assert "{" not in result.stdout.split("\n")[0], result.stdout  # typer's usage: {stage}
    for param in command.params:
        takes_value = param.param_type_name == "argument" or not getattr(param, "is_flag", True)
        if takes_value:
            assert param.metavar and param.metavar in result.stdout, (param.name, result.stdout)


def test_usage_error_names_the_argument_by_its_metavar():
    result = invoke("render")
    assert result.returncode == 2 and "Missing argument 'STAGE'" in result.stderr, result.stderr
