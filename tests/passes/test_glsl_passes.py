"""User GLSL passes declared in YAML: the three shipped examples against numpy versions of the
same maths, uniforms typed from YAML and changed by --set, compile and wiring errors that name
the user's file before any stage is opened."""

from __future__ import annotations

import os
import shutil
import signal
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml
from helpers.stages import DEFAULT_SCENE, REPO, small_lit_stage
from typer.testing import CliRunner

from usdrender.cli import app
from usdrender.errors import InputError
from usdrender.output.images import channels_by_name
from usdrender.pipeline import load_pipeline
from usdrender.yaml_safe import MAX_SHADER_BYTES

pytestmark = pytest.mark.gl
EXAMPLES = REPO / "pipelines" / "examples"
RES = "96x54"


def _uv(h: int, w: int) -> np.ndarray:
    ys, xs = np.mgrid[0:h, 0:w]
    return np.stack([(xs + 0.5) / w, 1.0 - (ys + 0.5) / h], -1)  # GL's origin is bottom-left


def test_vignette_example_matches_numpy_and_takes_set(render_to, tmp_path):
    stage = small_lit_stage(tmp_path)
    base, _ = render_to(stage, resolution=RES, overrides=["aovs=[]"])
    source = channels_by_name(base / "beauty.exr", ("R", "G", "B"))
    for strength in (0.9,):  # not the example's 0.6: --set reaches the uniform
        out, manifest = render_to(stage, pipeline=str(EXAMPLES / "vignette.yaml"),
                                  resolution=RES, overrides=[f"vignette.strength={strength}"])
        got = channels_by_name(out / "vignette.exr", ("R", "G", "B"))
        r2 = 2.0 * ((_uv(*got.shape[:2]) - 0.5) ** 2).sum(-1)
        np.testing.assert_allclose(got, source * (1.0 - strength * r2)[..., None], rtol=2e-3, atol=1e-3)
        # the chain continues through it: the tone map's input is the vignette's image
        np.testing.assert_array_equal(channels_by_name(out / "beauty.exr", ("R", "G", "B")), got)
        assert manifest["pipeline"]["passes"].index("vignette") == \
            manifest["pipeline"]["passes"].index("bloom") + 1


def test_heatmap_example_matches_numpy_and_is_a_side_view(render_to):
    out, _ = render_to(DEFAULT_SCENE, pipeline=str(EXAMPLES / "heatmap.yaml"), resolution=RES)
    lit = channels_by_name(out / "lighting.exr", ("R", "G", "B", "A")).astype(np.float64)
    y = lit[..., :3] @ [0.2126, 0.7152, 0.0722]
    with np.errstate(divide="ignore"):
        t = np.where(y > 0, np.clip((np.log2(y) + 6.0) / 8.0, 0.0, 1.0), 0.0)
    ramp = np.array([[0, 0, 1], [0, 1, 1], [0, 1, 0], [1, 1, 0], [1, 0, 0]], float)
    x = t * 4.0
    i = np.minimum(np.floor(x).astype(int), 3)
    expected = ramp[i] + (ramp[i + 1] - ramp[i]) * (x - i)[..., None]
    got = channels_by_name(out / "heatmap.exr", ("R", "G", "B", "A"))
    assert np.abs(got[..., :3] - expected).max() < 2e-3
    np.testing.assert_array_equal(got[..., 3], lit[..., 3])
    # a real spread: red highlights and blue-cyan (the sky dome's zenith, shaded sides)
    assert (got[..., 0] > 0.5).mean() > 0.05 and (got[..., 2] > 0.2).mean() > 0.05
    # chain: false: the beauty is the default pipeline's
    base, _ = render_to(DEFAULT_SCENE, resolution=RES, overrides=["aovs=[]"])
    np.testing.assert_array_equal(channels_by_name(out / "beauty.exr", ("R", "G", "B")),
                                  channels_by_name(base / "beauty.exr", ("R", "G", "B")))


def _shifted(a: np.ndarray, k: int, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """a at p + k along ``axis``, and whether p + k is inside the image."""
    out = np.zeros_like(a)
    inside = np.zeros(a.shape[:2], bool)
    src, dst = [slice(None)] * 2, [slice(None)] * 2
    src[axis] = slice(max(k, 0), a.shape[axis] + min(k, 0))
    dst[axis] = slice(max(-k, 0), a.shape[axis] + min(-k, 0))
    out[tuple(dst)] = a[tuple(src)]
    inside[tuple(dst)] = True
    return out, inside


def test_outline_compute_example_matches_numpy(render_to):
    out, _ = render_to(DEFAULT_SCENE, pipeline=str(EXAMPLES / "outline.yaml"), resolution="192x108",
                       overrides=["outline.ink=[1.0, 0.0, 1.0]"])
    z = channels_by_name(out / "depth.exr", ("Z",))[..., 0].astype(np.float64)
    n = channels_by_name(out / "normal.exr", ("N.x", "N.y", "N.z")).astype(np.float64)
    covered = z > 0
    h, w = z.shape
    edge = np.zeros_like(covered)
    for axis in (0, 1):
        (za, ina), (zb, inb) = _shifted(z, -1, axis), _shifted(z, 1, axis)
        (na, _), (nb, _) = _shifted(n, -1, axis), _shifted(n, 1, axis)
        ca, cb = ina & (za > 0), inb & (zb > 0)
        edge |= (ina & (ca != covered)) | (inb & (cb != covered))
        both = covered & ca & cb
        edge |= both & (np.abs(za + zb - 2 * z) > 0.02 * z)
        edge |= covered & ca & ((na * n).sum(-1) < 0.7)
        edge |= covered & cb & ((nb * n).sum(-1) < 0.7)
    got = channels_by_name(out / "outline.exr", ("R", "G", "B"))
    inked = np.all(got == [1.0, 0.0, 1.0], axis=-1)
    assert 0.02 < edge.mean() < 0.15  # object outlines, not the grazing floor
    assert (inked == edge).mean() > 0.995  # a few pixels at the threshold round the other way


def _user_pass(tmp_path, frag: str, uniforms: str = "{strength: 0.5}", source: str = "bloom") -> str:
    folder = tmp_path / "mine"
    folder.mkdir(exist_ok=True)
    (folder / "mine.frag").write_text(frag)
    (folder / "p.yaml").write_text(textwrap.dedent(f"""\
        extends: default
        insert_after:
          bloom:
            - name: mine
              type: glsl
              shader: mine.frag
              inputs: {{source: {source}}}
              uniforms: {uniforms}
              aov: {{name: mine}}
        aovs: [mine]
        """))
    return str(folder / "p.yaml")


VIGNETTE = (EXAMPLES / "vignette.frag").read_text()


def test_a_user_pass_from_a_temporary_folder_renders(tmp_path, render_to):
    out, _ = render_to(small_lit_stage(tmp_path), pipeline=_user_pass(tmp_path, VIGNETTE), resolution=RES)
    assert channels_by_name(out / "mine.exr", ("R",)).max() > 0


def test_a_syntax_error_names_the_users_file_and_line_before_the_stage_opens(tmp_path, render_to):
    broken = VIGNETTE.replace("float r2 = ", "float r2 = )")
    path = _user_pass(tmp_path, broken)
    with pytest.raises(InputError) as info:
        render_to(tmp_path / "no_such_stage.usda", pipeline=path, resolution=RES)
    line = 1 + broken.splitlines().index(next(x for x in broken.splitlines() if "r2 = )" in x))
    assert f"{tmp_path / 'mine' / 'mine.frag'}:{line}:" in str(info.value)
    assert "p.yaml:6: passes[8].shader: shader compile error: " in str(info.value)  # the YAML's key
    assert "no_such_stage" not in str(info.value)


@pytest.mark.parametrize("uniforms, message", [
    ("{strength: [1, 2]}", "p.yaml:8: passes[8].uniforms.strength: mine.frag: uniform u_strength is a "
                           "float in the shader, not [1, 2]"),
    ("{strenght: 0.5}", "p.yaml:8: passes[8].uniforms.strenght: mine.frag declares no uniform u_strenght"),
])
def test_uniforms_are_typed_from_their_yaml_values(tmp_path, render_to, uniforms, message):
    with pytest.raises(InputError) as info:
        render_to(DEFAULT_SCENE, pipeline=_user_pass(tmp_path, VIGNETTE, uniforms), resolution=RES)
    assert message in str(info.value)


def test_a_user_pass_reading_nothing_names_both(tmp_path):
    with pytest.raises(InputError) as info:
        load_pipeline(_user_pass(tmp_path, VIGNETTE, source="nowhere"))
    assert "pass mine reads 'nowhere', which no earlier pass produces" in str(info.value)


def test_a_missing_shader_file_is_named_at_validation(tmp_path):
    path = _user_pass(tmp_path, VIGNETTE)
    (tmp_path / "mine" / "mine.frag").unlink()
    with pytest.raises(InputError) as info:
        load_pipeline(path)
    assert "p.yaml:6: passes[8].shader: no such file" in str(info.value) and "mine.frag" in str(info.value)


def test_examples_ship_in_the_package(tmp_path):
    copy = tmp_path / "examples"
    shutil.copytree(EXAMPLES, copy)
    for name in ("vignette", "heatmap", "outline"):
        assert load_pipeline(f"examples/{name}").pass_named(name).type_name == "glsl"
        assert load_pipeline(str(copy / f"{name}.yaml")).pass_named(name) is not None


# ---- bad shader files: exit 2 naming the file and the including line, never a hang --------------

def _cli(*args) -> object:
    """`usdrender ARGS` in this process, stopped by SIGALRM after 60 s: a read that blocks (a
    FIFO) fails the test instead of hanging the suite."""
    def stop(signum, frame):
        raise TimeoutError("usdrender did not return in 60 s")

    previous = signal.signal(signal.SIGALRM, stop)
    signal.alarm(60)
    try:
        return CliRunner().invoke(app, [str(a) for a in args])
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def _render_user_pass(tmp_path, frag: str):
    path = _user_pass(tmp_path, frag)
    return _cli("render", small_lit_stage(tmp_path), "-p", path, "-o", tmp_path / "out", "--res", "32x18")


def _including(include: str) -> str:
    return VIGNETTE.replace("#version 430\n", f'#version 430\n#include "{include}"\n', 1)


def _bad_includes(folder):
    os.mkfifo(folder / "fifo")
    (folder / "sub").mkdir()
    (folder / "latin1.glsl").write_bytes(b"// caf\xe9\n")
    (folder / "big.glsl").write_bytes(b"//" + b" " * MAX_SHADER_BYTES + b"\n")
    (folder / "deep0.glsl").write_text('#include "deep0.glsl"\n#include "deep1.glsl"\n')
    for i in range(1, 40):
        (folder / f"deep{i}.glsl").write_text(f'#include "deep{i + 1}.glsl"\n')
    (folder / "deep40.glsl").write_text("\n")


@pytest.mark.parametrize("include, message", [
    ("fifo", "{mine}/fifo: a FIFO, not a regular file"),
    ("/dev/zero", "/dev/zero: a device, not a regular file"),
    ("sub", "{mine}/sub: a folder, not a regular file"),
    ("big.glsl", "{mine}/big.glsl: 1,048,579 bytes, over the 1,048,576-byte limit for shader files"),
    ("latin1.glsl", "{mine}/latin1.glsl:1:7: not UTF-8 text (byte 0xe9)"),
    ("missing.glsl", "no such file (looked for {mine}/missing.glsl, then shaders/missing.glsl)"),
    ("deep0.glsl", "{mine}/deep30.glsl:1: #include \"deep31.glsl\": includes nested deeper than "
                   "32 files"),
])
def test_a_bad_include_is_exit_2_naming_the_including_line(tmp_path, include, message):
    mine = tmp_path / "mine"
    mine.mkdir()
    _bad_includes(mine)
    result = _render_user_pass(tmp_path, _including(include))
    assert result.exit_code == 2, result.output
    first = "" if include == "deep0.glsl" else f'{mine}/mine.frag:2: #include "{include}": '
    text = " ".join(result.output.split())
    assert f"error: {mine}/p.yaml:6: passes[8].shader: " in text  # the YAML's key, then the file's line
    assert f"{first}{message.format(mine=mine)}" in text
    assert "Traceback" not in result.output and not (tmp_path / "out").exists()


@pytest.mark.parametrize("make, message", [
    (lambda p: (p.unlink(), os.mkfifo(p)), "passes[8].shader: {mine}/mine.frag: a FIFO, not a "
                                           "regular file"),
    (lambda p: (p.unlink(), p.mkdir()), "passes[8].shader: {mine}/mine.frag: a folder, not a "
                                        "regular file"),
    (lambda p: p.write_bytes(b"#version 430\n\xff\n"), "passes[8].shader: {mine}/mine.frag:2:1: not "
                                                       "UTF-8 text (byte 0xff)"),
])
def test_a_bad_shader_file_is_named_at_its_yaml_line(tmp_path, make, message):
    path = _user_pass(tmp_path, VIGNETTE)
    make(tmp_path / "mine" / "mine.frag")
    result = _cli("render", DEFAULT_SCENE, "-p", path, "-o", tmp_path / "out")
    assert result.exit_code == 2, result.output
    assert f"p.yaml:6: {message.format(mine=tmp_path / 'mine')}" in " ".join(result.output.split())


# ---- declarations GL cannot run: exit 2 at validation, with the valid range ---------------------

def _declared(tmp_path, **entry) -> str:
    """A pipeline extending default with one glsl pass `mine` of these keys after bloom; its
    shaders are the vignette and outline examples."""
    folder = tmp_path / "mine"
    folder.mkdir(exist_ok=True)
    (folder / "mine.frag").write_text(VIGNETTE)
    (folder / "mine.comp").write_text((EXAMPLES / "outline.comp").read_text())
    entry = {"name": "mine", "type": "glsl", "inputs": {"source": "bloom"}, **entry}
    if "compute" not in entry:
        entry.setdefault("shader", "mine.frag")
    (folder / "p.yaml").write_text(yaml.safe_dump({"extends": "default",
                                                   "insert_after": {"bloom": [entry]}}))
    return str(folder / "p.yaml")


def _outputs(n: int, fmt: str = "rgba32f", scales=()) -> dict:
    return {f"o{i}": {"format": fmt, **({"scale": scales[i]} if i < len(scales) else {})}
            for i in range(n)}


@pytest.mark.parametrize("entry, message", [
    ({"compute": "mine.comp", "workgroup": [0, 0]},
     "passes[8].workgroup: each side is 1 to 1024 and x * y at most 1024, the invocations GL "
     "guarantees (got [0, 0])"),
    ({"compute": "mine.comp", "workgroup": [64, 64]}, "(got [64, 64])"),
    ({"outputs": _outputs(64)},
     "passes[8].outputs: a glsl pass has 1 to 8 outputs, the colour attachments (and compute image "
     "units) GL guarantees (got 64)"),
    ({"outputs": {}}, "passes[8].outputs: a glsl pass has 1 to 8 outputs"),
    ({"outputs": _outputs(2, "rgba16f", (1, 2))},
     "passes[8].outputs: a fragment shader draws all its outputs in one framebuffer, so they need "
     "one scale (got o0: 1, o1: 2)"),
    ({"outputs": {"a.b": {}}}, "passes[8].outputs: output names are letters, digits and _"),
])
def test_declarations_gl_cannot_run_are_exit_2_with_the_valid_range(tmp_path, entry, message):
    result = _cli("render", DEFAULT_SCENE, "-p", _declared(tmp_path, **entry), "-o", tmp_path / "out")
    assert result.exit_code == 2, result.output
    text = " ".join(result.output.split())
    assert text.startswith(f"error: {tmp_path / 'mine' / 'p.yaml'}:") and message in text, text


def test_eight_outputs_render_and_a_context_with_fewer_is_named(tmp_path):
    result = _cli("render", small_lit_stage(tmp_path), "-p", _declared(tmp_path, outputs=_outputs(8)),
                  "-o", tmp_path / "out", "--res", "16x16")
    assert result.exit_code == 0, result.output
    pipeline = load_pipeline(_declared(tmp_path, outputs=_outputs(8)))
    spec = pipeline.pass_named("mine")
    with pytest.raises(InputError) as info:
        spec.instantiate()._check_gl_limits({"GL_MAX_COLOR_ATTACHMENTS": 4, "GL_MAX_DRAW_BUFFERS": 8})
    located = str(pipeline.located(spec, info.value))
    assert "p.yaml:" in located and "passes[8].outputs: 8 outputs, over the 4 colour attachments" in located


# ---- AOV names: never one another pass offers or the writer reserves ----------------------------

TAKEN = ("CryptoAsset, CryptoMaterial, CryptoObject, albedo, beauty, bloom, depth, diffuse, "
         "display, dome_occlusion, elementId, emission, indirect, instanceId, lightgroup_*, lighting, "
         "material, motion, normal, position, primId, shadow, specular, ssao, ssr, tonemapped, transmission, "
         "transparent")


@pytest.mark.parametrize("name, by", [("depth", "pass gbuffer"), ("beauty", "pass tonemap"),
                                      ("display", "pass display"), ("bloom", "pass bloom"),
                                      ("lightgroup_key", "pass lighting")])
def test_an_aov_name_another_pass_offers_is_exit_2_listing_the_taken_names(tmp_path, name, by):
    result = _cli("render", DEFAULT_SCENE, "-p", _declared(tmp_path, aov={"name": name}),
                  "-o", tmp_path / "out")
    assert result.exit_code == 2, result.output
    assert f"passes[8].aov.name: AOV {name!r} is taken by {by}; name it otherwise (taken: " \
           f"{TAKEN})" in " ".join(result.output.split())


def test_two_glsl_passes_of_one_aov_name_name_the_second(tmp_path):
    first = _declared(tmp_path, aov={"name": "mine"})
    doc = yaml.safe_load(Path(first).read_text())
    second = {**doc["insert_after"]["bloom"][0], "name": "again", "inputs": {"source": "mine"}}
    doc["insert_after"]["bloom"].append(second)
    (tmp_path / "mine" / "p.yaml").write_text(yaml.safe_dump(doc))
    result = _cli("render", DEFAULT_SCENE, "-p", first, "-o", tmp_path / "out")
    assert result.exit_code == 2, result.output
    assert "passes[9].aov.name: AOV 'mine' is taken by pass mine;" in " ".join(result.output.split())


def test_the_writers_names_are_reserved_without_the_passes_that_offer_them(tmp_path):
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "mine.frag").write_text(VIGNETTE)
    (folder / "p.yaml").write_text(textwrap.dedent("""\
        passes:
          - forward: {}
          - {name: mine, type: glsl, shader: mine.frag, uniforms: {strength: 0.5},
             aov: {name: beauty}}
        aovs: []
        """))
    result = _cli("render", DEFAULT_SCENE, "-p", folder / "p.yaml", "-o", tmp_path / "out")
    assert result.exit_code == 2, result.output
    assert "p.yaml:4: passes[1].aov.name: AOV 'beauty' is taken by the writer (beauty.exr and " \
           "beauty.png); name it otherwise (taken: beauty, depth, diffuse, display, emission, " \
           "indirect, lightgroup_*, lighting, position, specular)" \
           in " ".join(result.output.split())


# ---- uniforms GL cannot hold and ports the shader does not declare ------------------------------

COMPUTE = """#version 430
layout(local_size_x = 8, local_size_y = 8) in;
uniform sampler2D u_source;
uniform int u_n;
uniform uint u_u;
uniform float u_f;
layout(rgba16f) uniform writeonly image2D u_out;
void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    imageStore(u_out, p, texelFetch(u_source, p, 0) * float(u_n + int(u_u)) * u_f);
}
"""


@pytest.mark.parametrize("entry, message", [
    ({"uniforms": {"n": 2**40}}, "passes[8].uniforms.n: mine.comp: uniform u_n is an int in the shader, "
                                 "not 1099511627776 (int: -2147483648 to 2147483647)"),
    ({"uniforms": {"n": True}}, "uniform u_n is an int in the shader, not True"),
    ({"uniforms": {"u": -1}}, "uniform u_u is a uint in the shader, not -1 (uint: 0 to 4294967295)"),
    ({"uniforms": {"f": 1e39}}, "uniform u_f is a float in the shader, not 1e+39 (float: 3.4e38 at "
                                "most)"),
    ({"outputs": {"out": {}, "mask": {"format": "r8"}}},
     "passes[8].outputs.mask: mine.comp declares no image u_mask for the output mask"),
    ({"inputs": {"source": "bloom", "depth": "gbuffer.depth"}},
     "passes[8].inputs.depth: mine.comp declares no sampler u_depth for the input depth"),
])
def test_values_gl_cannot_hold_and_undeclared_ports_are_exit_2(tmp_path, entry, message):
    path = _declared(tmp_path, compute="mine.comp", **entry)
    (tmp_path / "mine" / "mine.comp").write_text(COMPUTE)
    result = _cli("render", DEFAULT_SCENE, "-p", path, "-o", tmp_path / "out", "--res", "16x16")
    assert result.exit_code == 2, result.output
    text = " ".join(result.output.split())
    assert text.startswith("error: ") and "p.yaml:" in text and message in text, text
