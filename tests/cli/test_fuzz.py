"""Fuzzing with Hypothesis over the three inputs a user or a downloaded file controls: pipeline
YAML, --set values, and mesh topology (with product names that try to leave -o); and GLSL pass
declarations (shader files, includes, outputs, workgroups, AOV names, uniforms); and transforms
(zero, negative and huge scales on prims and PointInstancer entries). For every example: exit 0
or 2, no traceback or internal error, no file outside -o, no partial file left.

Bounded so the whole module runs in well under a minute here: renders are 16 x 16 or smaller,
in-process (typer's CliRunner), derandomized (the same examples every run) and without an
example database in the repository."""

from __future__ import annotations

import json
import os
import signal
import string
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
import yaml
from helpers.stages import write_stage
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st
from pydantic_core import to_jsonable_python
from typer.testing import CliRunner

from usdrender.cli import app
from usdrender.passes import REGISTRY

pytestmark = pytest.mark.gl


def _fuzz_examples(default: int) -> int:
    """`USDRENDER_FUZZ_EXAMPLES=1000 pytest tests/cli/test_fuzz.py` for a long run; `make test`
    runs ``default``."""
    return int(os.environ.get("USDRENDER_FUZZ_EXAMPLES") or default)


FUZZ = settings(max_examples=_fuzz_examples(30), deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

CUBE = '''
def Camera "Cam" {
    double3 xformOp:translate = (0, 0, 6)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Cube "Box" {
}
def SphereLight "Light" {
    float inputs:intensity = 20
    double3 xformOp:translate = (2, 3, 4)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
'''

# YAML values of every kind a mutation can put anywhere
SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(-(2**40), 2**40),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0, 1, -1, 0.5, 1e300, -1e-300]),
    st.text(string.printable, max_size=12),
    st.sampled_from(["preview_surface", "blinn_phong", "tiled", "volumes", "clustered", "fullscreen",
                     "reinhard", "aces_fitted", "none", "agx", "lighting", "hdr.ssr", "gbuffer.depth",
                     "forward.depth", "hdr.transparent", "ssao", "16x16", "half", "float", "zip"]))
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(st.text(max_size=6), inner,
                                                                       max_size=3)),
                      max_leaves=8)


def _plausible(model, field: str):
    """Values near what a field takes: its default, numbers around it, other enum choices."""
    info = model.model_fields[field]
    # as YAML can hold it: a nested model (lighting.shadows) or a mapping of models (a GLSL
    # pass's outputs) as mappings of their keys
    default = to_jsonable_python(info.get_default(call_default_factory=True))
    choices = [default]
    if isinstance(default, (int, float)) and not isinstance(default, bool):
        return st.one_of(st.just(default), st.integers(0, 64), st.floats(0, 4 * float(default) + 1))
    if isinstance(default, str):
        choices += ["lighting", "hdr.ssr", "hdr.transparent", "gbuffer.depth", "blinn_phong", "gtao",
                    "volumes", "clustered", "fullscreen", "aces_fitted", "agx", "none"]
    if isinstance(default, bool):
        choices.append(not default)
    return st.sampled_from(choices)


def _often(draw, likely, other):
    """Mostly ``likely``, so that many examples get past validation and render."""
    return draw(likely) if draw(st.sampled_from([True, True, True, False])) else draw(other)


@st.composite
def pass_params(draw, name: str, chaos: bool):
    """Parameters of pass ``name``: plausible values, or (``chaos``) anything, unknown keys too."""
    model = REGISTRY[name].Params
    fields = [*model.model_fields, *(["junk"] if chaos else [])]
    params = {}
    for field in draw(st.lists(st.sampled_from(fields), max_size=3, unique=True)) if fields else []:
        plausible = _plausible(model, field) if field != "junk" else VALUES
        params[field] = _often(draw, plausible, VALUES) if chaos else draw(plausible)
    return params


@st.composite
def pass_entries(draw, chaos: bool):
    names = [*REGISTRY, *(["bogus"] if chaos else [])]
    name = draw(st.sampled_from(names))
    return {name: draw(pass_params(name, chaos)) if name in REGISTRY else draw(VALUES)}


BASE_PASSES = [{"gbuffer": {}}, {"lighting": {}}, {"tonemap": {}}, {"display": {}}]
DAMAGE = [b"&a ", b"*a", b"[", b"{", b": ", b"\t", b"\n  - ", b"<<: *a\n", b"\x00",
          b"!!python/object:os.system ", b"\nversion: 1\n"]
# whole-file damage: a Latin-1 comment (another editor's encoding), a deep list, an alias bomb
WHOLE = [b"# caf\xe9\n", b"z: " + b"[" * 1000 + b"]" * 1000 + b"\n",
         b"a: &a [l,l,l,l,l,l,l,l,l]\n" + b"".join(
             f"{c}: &{c} [{','.join([f'*{p}'] * 9)}]\n".encode() for p, c in zip("abcdefg", "bcdefgh",
                                                                               strict=True))]
SETTINGS = {"ssaa": [1, 2, 4], "aovs": [["depth", "normal", "albedo"], ["lighting"], []],
            "colour": [{"view": "Raw"}, {"display": "Display P3 - Display"},
                       {"view": "ACES 2.0 - SDR 100 nits (Rec.709)"}],
            "output": [{"exr_precision": "float", "compression": "piz"}, {"compression": "none"}],
            "resolution": [[8, 8], "12x10"]}


@st.composite
def pipelines(draw) -> bytes:
    """A valid pipeline changed: passes edited, inserted, replaced or removed and settings set,
    with plausible values; one example in three is chaos (any value anywhere, unknown keys,
    damaged bytes: YAML syntax, aliases, NUL, bad UTF-8, Python tags)."""
    chaos = draw(st.sampled_from([False, False, True]))
    doc = {"version": draw(VALUES) if chaos and draw(st.booleans()) else 1, "resolution": [16, 16],
           "passes": list(BASE_PASSES)}
    for _ in range(draw(st.integers(0, 3))):
        i = draw(st.integers(0, len(doc["passes"])))
        action = draw(st.sampled_from(["edit", "insert", "replace", "remove"]))
        if action == "insert":
            doc["passes"].insert(i, draw(pass_entries(chaos)))
        elif i < len(doc["passes"]) and action == "remove":
            doc["passes"].pop(i)
        elif i < len(doc["passes"]) and action == "edit":
            name = next(iter(doc["passes"][i]))
            doc["passes"][i] = {name: draw(pass_params(name, chaos))}
        elif i < len(doc["passes"]):
            doc["passes"][i] = draw(pass_entries(chaos))
    keys = [*SETTINGS, *(["zz"] if chaos else [])]
    for key in draw(st.lists(st.sampled_from(keys), max_size=2, unique=True)):
        plausible = st.sampled_from(SETTINGS.get(key, [None]))
        doc[key] = _often(draw, plausible, VALUES) if chaos else draw(plausible)
    text = yaml.safe_dump(doc, allow_unicode=True).encode()
    for _ in range(draw(st.integers(0, 2)) if chaos else 0):
        at = draw(st.integers(0, len(text)))
        text = text[:at] + draw(st.sampled_from(DAMAGE)) + text[at:]
    for whole in WHOLE if chaos else []:
        if draw(st.booleans()):
            text = whole + text
    return text


@contextmanager
def _sandbox() -> Iterator[tuple[Path, Path]]:
    """A fresh folder per example, removed after it: the sandbox (watched) and -o inside it, two
    levels down, so an escaping name lands where it can be seen."""
    with tempfile.TemporaryDirectory(prefix="fuzz-", ignore_cleanup_errors=True) as name:
        root = Path(name)
        (root / "a").mkdir()
        yield root, root / "a" / "out"


def _files(root: Path) -> set[Path]:
    return {p for p in root.rglob("*") if p.is_file()}


def _check(result, root: Path, out: Path, inputs: set[Path]) -> None:
    event(f"exit {result.exit_code}")  # --hypothesis-show-statistics: how many rendered
    assert result.exit_code in (0, 2), result.output
    assert "Traceback" not in result.output and "internal error" not in result.output, result.output
    outside = {p for p in _files(root) - inputs if out not in p.parents}
    assert not outside, outside
    assert not [p for p in _files(root) if ".partial-" in p.name], result.output
    if result.exit_code == 2 and (out / "render.json").exists() and "--strict" in result.output:
        # a range stopped by --strict at a later frame keeps what it committed before, listed
        listed = {f["file"] for f in json.loads((out / "render.json").read_text())["files"]}
        assert {str(p.relative_to(out)) for p in _files(out)} <= listed | {".usdrender.lock"}
    elif result.exit_code == 2:
        assert not out.exists() or not any(out.iterdir()), result.output  # nothing written


def _render(args) -> object:
    return CliRunner().invoke(app, [str(a) for a in args])


BASIC = yaml.safe_dump({"version": 1, "passes": BASE_PASSES}).encode()


@FUZZ
@given(text=pipelines())
@example(text=WHOLE[2] + BASIC)  # what main could not survive, always among the examples
@example(text=WHOLE[0] + BASIC)
@example(text=WHOLE[1] + BASIC)
def test_fuzzed_pipelines(text):
    with _sandbox() as (root, out):
        stage = write_stage(root, CUBE)
        pipe = root / "pipe.yaml"
        pipe.write_bytes(text)
        result = _render(["render", stage, "-p", pipe, "-o", out, "--res", "16x16"])
        _check(result, root, out, {stage, pipe})


SET_KEYS = [f"{name}.{field}" for name in ("gbuffer", "lighting", "tonemap", "display")
            for field in REGISTRY[name].Params.model_fields] + [
    "lighting.bogus", "ssao.radius", "resolution", "ssaa", "aovs", "colour.view", "colour.display",
    "colour.working_space", "colour.config", "output.compression", "output.exr_precision", "version",
    "passes", "nope.x", "lighting", "tonemap.exposure.x"]


def _yaml_text(value) -> str:
    return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...").strip()


@st.composite
def set_values(draw) -> tuple[str, str]:
    key = draw(st.sampled_from(SET_KEYS))
    name, _, field = key.partition(".")
    model = REGISTRY[name].Params if name in REGISTRY else None
    plausible = _plausible(model, field) if model and field in model.model_fields else SCALARS
    kind = draw(st.sampled_from(["plausible", "hostile", "plausible", "any"]))
    if kind == "hostile":
        return key, draw(st.sampled_from(HOSTILE_VALUES))
    if kind == "any":
        return key, draw(VALUES.map(_yaml_text) | st.text(max_size=10))
    return key, draw(plausible.map(_yaml_text))


# deep nesting (a RecursionError on main), Python tags, non-finite numbers, a recursive alias,
# a duplicate key, an escaped non-UTF-8 byte
HOSTILE_VALUES = ["[" * 1000 + "]" * 1000, "!!python/name:os.system", ".nan", "-.inf", "1e999",
                  "&a [*a]", "{a: 1, a: 2}", "'\\xff'"]


@FUZZ
@given(sets=st.lists(set_values(), min_size=1, max_size=3))
@example(sets=[("lighting.ambient", HOSTILE_VALUES[0])])
@example(sets=[("tonemap.exposure", "&a [*a]")])
def test_fuzzed_set_values(sets):
    with _sandbox() as (root, out):
        stage = write_stage(root, CUBE)
        args = ["render", stage, "-p", "deferred_basic", "-o", out, "--res", "16x16"]
        for key, value in sets:
            args += ["--set", f"{key}={value}"]
        _check(_render(args), root, out, {stage})


NUMBERS = st.one_of(st.floats(-10, 10), st.sampled_from([float("nan"), float("inf"), -float("inf"),
                                                         1e38, -3e38, 1e39, 0.0, 1e-45]))


def _usda_number(x: float) -> str:
    return {"nan": "nan", "inf": "inf", "-inf": "-inf"}.get(repr(x), repr(x))


@st.composite
def meshes(draw) -> str:
    n_points = draw(st.integers(0, 9))
    points = draw(st.lists(st.tuples(NUMBERS, NUMBERS, NUMBERS), min_size=n_points, max_size=n_points))
    counts = draw(st.lists(st.integers(-2, 6), max_size=5))
    indices = draw(st.lists(st.integers(-2, 11) | st.sampled_from([2**31 - 1, 2**40]),
                            max_size=sum(max(c, 0) for c in counts) + 2))
    extra = ""
    if draw(st.booleans()):
        normals = draw(st.lists(st.tuples(NUMBERS, NUMBERS, NUMBERS), max_size=n_points + 1))
        extra += "    normal3f[] normals = [" + ", ".join(
            "(" + ", ".join(map(_usda_number, n)) + ")" for n in normals) + ']\n'
    if draw(st.booleans()):
        extra += f'    uniform token subdivisionScheme = "{draw(st.sampled_from(["none", "bilinear"]))}"\n'
    if draw(st.booleans()):
        extra += f'    token orientation = "{draw(st.sampled_from(["leftHanded", "rightHanded"]))}"\n'
    if draw(st.booleans()):
        t = draw(st.tuples(NUMBERS, NUMBERS, NUMBERS))
        extra += (f"    double3 xformOp:translate = ({', '.join(map(_usda_number, t))})\n"
                  '    uniform token[] xformOpOrder = ["xformOp:translate"]\n')
    pts = ", ".join("(" + ", ".join(map(_usda_number, p)) + ")" for p in points)
    return (f'def Mesh "M" {{\n    int[] faceVertexCounts = [{", ".join(map(str, counts))}]\n'
            f'    int[] faceVertexIndices = [{", ".join(map(str, indices))}]\n'
            f"    point3f[] points = [{pts}]\n{extra}}}\n")


PRODUCT_NAMES = st.sampled_from([
    "beauty.exr", "../escape.exr", "../../escape.exr", "sub/../../escape.exr", "render.json", "", ".",
    "sub/", "{root}/abs.exr", "shot.$F4.exr", "x.png", "a.exr/b.exr", "..", "x.bmp"])


NAN_TRIANGLE = ('def Mesh "M" {\n    int[] faceVertexCounts = [3]\n    int[] faceVertexIndices = [0, 1, 2]\n'
                '    point3f[] points = [(0, 0, 0), (nan, 1, 0), (1, 0, 0)]\n}\n')


@FUZZ
@given(mesh=meshes(), product=st.none() | PRODUCT_NAMES, strict=st.booleans())
@example(mesh=NAN_TRIANGLE, product="../escape.exr", strict=False)
@example(mesh=NAN_TRIANGLE, product="render.json", strict=True)
def test_fuzzed_mesh_topology_and_product_names(mesh, product, strict):
    with _sandbox() as (root, out):
        body = CUBE + mesh
        if product is not None:
            body += f'''
def RenderSettings "Settings" {{
    int2 resolution = (8, 8)
    rel products = </Settings/P>
    def RenderProduct "P" {{
        token productName = "{product.format(root=root)}"
        rel orderedVars = </Settings/Color>
    }}
    def RenderVar "Color" {{
        string sourceName = "Ci"
    }}
}}
'''
        stage = write_stage(root, body)
        args = ["render", stage, "-p", "forward", "-o", out, "--res", "8x8"]
        args += ["--settings", "/Settings"] if product is not None else []
        args += ["--strict"] if strict else []
        _check(_render(args), root, out, {stage})


# ---- GLSL pass declarations ---------------------------------------------------------------------

GLSL_FUZZ = settings(FUZZ, max_examples=_fuzz_examples(30))
GLSL_FORMATS = ["r8", "rg8", "rgba8", "r16f", "rg16f", "rgba16f", "r32f", "rg32f", "rgba32f"]
# every kind of file an #include or a shader: key may name, made in the sandbox
INCLUDES = ["common/view_space.glsl", "common/brdf.glsl", "lib.glsl", "missing.glsl", "fifo", "sub",
            "/dev/zero", "latin1.glsl", "big.glsl", "self.glsl", "./lib.glsl", "../a/lib.glsl",
            "dangling.glsl", "sub/../lib.glsl"]
UNIFORM_VALUES = st.one_of(
    st.sampled_from([0.5, 1, -1, 0, True, False, 2**31, 2**40, -(2**31) - 1, 1e300, 3.5e38, "text",
                     [1.0, 0.0, 1.0], [1, 2, 3], [1, 2], [True, 1, 1], [], [1.0] * 5, None, {"a": 1}]),
    SCALARS)


def _glsl_files(root: Path) -> None:
    """What INCLUDES name: a library, a FIFO, a folder, Latin-1 text, a file over the limit, a
    dangling link, a file including itself."""
    (root / "lib.glsl").write_text("float lib_scale() { return 1.0; }\n")
    os.mkfifo(root / "fifo")
    (root / "sub").mkdir()
    (root / "latin1.glsl").write_bytes(b"// caf\xe9\n")
    (root / "big.glsl").write_bytes(b"//" + b" " * (1 << 20) + b"\n")
    (root / "self.glsl").write_text('#include "self.glsl"\n#include "./self.glsl"\n')
    (root / "dangling.glsl").symlink_to(root / "nowhere.glsl")


@st.composite
def glsl_passes(draw) -> tuple[dict, str, str]:
    """(the glsl pass's YAML entry, its shader file name, the shader's text): a fragment or compute
    shader declaring some outputs and uniforms and including something; the entry's workgroup,
    outputs, formats, AOV and uniforms near or off what the shader declares."""
    compute = draw(st.booleans())
    n_out = draw(st.sampled_from([1, 1, 2, 3, 8, 9, 0, 64]))
    names = draw(st.lists(st.sampled_from(["out", "o1", "o2", "mask", "a.b", "", "u_x", "out "]),
                          min_size=n_out, max_size=n_out, unique=True)) if n_out < 9 else [
        f"o{i}" for i in range(n_out)]
    outputs = {}
    for name in names:
        decl = {}
        if draw(st.booleans()):
            decl["format"] = draw(st.sampled_from([*GLSL_FORMATS, "rgb8", "depth32f", 3]))
        if draw(st.sampled_from([False, False, True])):
            decl["scale"] = draw(st.sampled_from([1, 2, 16, 0, 17, True, 1.5]))
        outputs[name] = decl
    workgroup = draw(st.sampled_from([[8, 8], [8, 8], [1, 1], [16, 4], [0, 0], [1024, 1], [32, 32],
                                      [33, 32], [-1, 8], [8], [8, 8, 8], "8x8", [True, 8],
                                      [2**40, 1]]))
    uniforms = draw(st.dictionaries(st.sampled_from(["strength", "strenght", "ink", "n", "flag",
                                                     "size", "u"]), UNIFORM_VALUES, max_size=3))
    entry: dict = {"name": "mine", "type": "glsl", "inputs": {"source": "lighting"},
                   "outputs": outputs, "uniforms": uniforms}
    if compute:
        entry["workgroup"] = workgroup
    if draw(st.booleans()):
        entry["aov"] = {"name": draw(st.sampled_from(["mine", "mine", "depth", "beauty", "display",
                                                      "lighting", "glsl", "x.y", "1bad", "tonemapped"])),
                        **({"kind": draw(st.sampled_from(["colour", "data", "depth"]))}
                           if draw(st.booleans()) else {}),
                        **({"output": draw(st.sampled_from([*names, "nope"]))}
                           if names and draw(st.booleans()) else {})}
    if draw(st.sampled_from([False, False, False, True])):
        entry["chain"] = draw(st.sampled_from([False, 1, "no"]))
    # the shader: declares the first few outputs and some uniforms, includes zero or more files
    declared = [n for n in names if n.isidentifier()][:draw(st.integers(0, 3))]
    includes = draw(st.lists(st.sampled_from(INCLUDES), max_size=2))
    types = {"strength": "float", "ink": "vec3", "n": "int", "flag": "bool", "u": "uint"}
    lines = ["#version 430", *[f'#include "{i}"' for i in includes], "uniform sampler2D u_source;"]
    lines += [f"uniform {t} u_{n};" for n, t in types.items() if draw(st.booleans())]
    if compute:
        x, y = (workgroup if draw(st.booleans()) and isinstance(workgroup, list) and len(workgroup) == 2
                and all(isinstance(v, int) and 1 <= v <= 64 for v in workgroup) else (8, 8))
        lines.append(f"layout(local_size_x = {x}, local_size_y = {y}) in;")
        lines += [f"layout(rgba16f) uniform writeonly image2D u_{n};" for n in declared]
        body = "ivec2 p = ivec2(gl_GlobalInvocationID.xy);\n" + "".join(
            f"imageStore(u_{n}, p, texelFetch(u_source, p, 0));\n" for n in declared)
    else:
        lines += [f"layout(location = {i}) out vec4 o_{n};" for i, n in enumerate(declared)]
        body = "".join(f"o_{n} = texelFetch(u_source, ivec2(gl_FragCoord.xy), 0);\n" for n in declared)
    text = "\n".join(lines) + "\nvoid main() {\n" + body + "}\n"
    name = draw(st.sampled_from(["mine.comp" if compute else "mine.frag"] * 6 + [
        "fifo", "sub", "/dev/zero", "latin1.glsl", "missing.frag"]))
    entry["compute" if compute else "shader"] = name
    return entry, name, text


def _alarm(signum, frame):
    raise TimeoutError("a render of a fuzzed glsl pass did not return in 60 s")


@GLSL_FUZZ
@given(declared=glsl_passes())
@example(declared=({"name": "mine", "type": "glsl", "inputs": {"source": "lighting"},
                    "compute": "mine.comp", "workgroup": [0, 0], "outputs": {"out": {}}},
                   "mine.comp", "#version 430\nlayout(local_size_x = 8, local_size_y = 8) in;\n"
                   "uniform sampler2D u_source;\nlayout(rgba16f) uniform writeonly image2D u_out;\n"
                   "void main() {}\n"))
@example(declared=({"name": "mine", "type": "glsl", "inputs": {"source": "lighting"},
                    "shader": "mine.frag", "outputs": {"out": {}}, "uniforms": {"n": 2**40}},
                   "mine.frag", '#version 430\n#include "fifo"\nuniform sampler2D u_source;\n'
                   "uniform int u_n;\nvoid main() {}\n"))
def test_fuzzed_glsl_passes(declared):
    """Never exit 1, never a hang (SIGALRM after 60 s), whatever the glsl pass declares."""
    entry, name, text = declared
    with _sandbox() as (root, out):
        stage = write_stage(root, CUBE)
        _glsl_files(root)
        if name.startswith("mine."):
            (root / name).write_text(text)
        passes = [*BASE_PASSES[:2], entry, *BASE_PASSES[2:]]
        aov = entry.get("aov", {}).get("name")
        pipe = root / "pipe.yaml"
        pipe.write_text(yaml.safe_dump({"version": 1, "resolution": [16, 16], "passes": passes,
                                        "aovs": [aov] if isinstance(aov, str) else []}))
        inputs = _files(root)
        previous = signal.signal(signal.SIGALRM, _alarm)
        signal.alarm(60)
        try:
            result = _render(["render", stage, "-p", pipe, "-o", out, "--res", "16x16"])
        finally:
            signal.alarm(0)
            signal.signal(signal.SIGALRM, previous)
        _check(result, root, out, inputs)


# ---- transforms ---------------------------------------------------------------------------------

# scales an animator, an exporter or a hostile file gives: zero (hiding), negative (mirroring),
# denormal, huge, beyond float32 and non-finite
SCALE_VALUES = st.one_of(st.floats(-3, 3), st.sampled_from([
    0.0, -0.0, 1e-30, -1e-30, 1e-45, 1e30, -1e30, 1e38, 3.4e38, -3.4e38, 1e39, float("nan"),
    float("inf"), -float("inf"), -1.0]))
SCALES = st.tuples(SCALE_VALUES, SCALE_VALUES, SCALE_VALUES) | st.sampled_from(
    [(0.0, 0.0, 0.0), (1.0, 0.0, 1.0), (-1.0, 1.0, 1.0), (1e-30, 1e-30, 1e-30), (1e30, 1e30, 1e30)])
QUATERNIONS = st.sampled_from(["(1, 0, 0, 0)", "(0, 0, 0, 0)", "(0.7071, 0.7071, 0, 0)", "(nan, 0, 0, 0)",
                               "(inf, 1, 0, 0)", "(-1, 0, 0, 0)", "(1e4, 0, 0, 1e4)"])


def _vec(values) -> str:
    return "(" + ", ".join(map(_usda_number, values)) + ")"


@st.composite
def transform_ops(draw, animated: bool) -> str:
    """A scale (animated over frames 1-3 when ``animated``), maybe a translate and a rotate."""
    if animated:
        samples = draw(st.lists(SCALES, min_size=3, max_size=3))
        ops = ["    float3 xformOp:scale.timeSamples = {" + ", ".join(
            f"{t}: {_vec(s)}" for t, s in zip((1, 2, 3), samples, strict=True)) + "}"]
    else:
        ops = [f"    float3 xformOp:scale = {_vec(draw(SCALES))}"]
    order = ["xformOp:scale"]
    if draw(st.booleans()):
        ops.append(f"    double3 xformOp:translate = {_vec(draw(st.tuples(NUMBERS, NUMBERS, NUMBERS)))}")
        order.insert(0, "xformOp:translate")
    if draw(st.booleans()):
        ops.append(f"    float3 xformOp:rotateXYZ = {_vec(draw(st.tuples(NUMBERS, NUMBERS, NUMBERS)))}")
        order.insert(len(order) - 1, "xformOp:rotateXYZ")
    ops.append(f"    uniform token[] xformOpOrder = {order}".replace("'", '"'))
    return "\n".join(ops) + "\n"


@st.composite
def transformed_stages(draw) -> tuple[str, bool]:
    """(stage body, animated): a few prims and a PointInstancer under scales of every kind,
    some inside a scaled Xform; animated ones are rendered as frames 1-3."""
    animated = draw(st.booleans())
    parts = []
    for i, kind in enumerate(draw(st.lists(st.sampled_from(["Cube", "Sphere", "Mesh", "Points"]),
                                           min_size=1, max_size=3))):
        body = {"Mesh": '    int[] faceVertexCounts = [3]\n    int[] faceVertexIndices = [0, 1, 2]\n'
                        '    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n',
                "Points": '    point3f[] points = [(0, 0, 0), (1, 1, 0)]\n',
                }.get(kind, "")
        prim = f'def {kind} "P{i}" {{\n{body}{draw(transform_ops(animated and i == 0))}}}\n'
        if draw(st.booleans()):  # inside a scaled parent
            prim = f'def Xform "G{i}" {{\n{draw(transform_ops(False))}{prim}}}\n'
        parts.append(prim)
    if draw(st.booleans()):
        n = draw(st.integers(1, 4))
        scales = draw(st.lists(SCALES, min_size=n, max_size=n + draw(st.sampled_from([0, 0, 0, 1]))))
        extra = ""
        if draw(st.booleans()):
            quats = draw(st.lists(QUATERNIONS, min_size=n, max_size=n))
            extra = f"    quath[] orientations = [{', '.join(quats)}]\n"
        parts.append(f'''def PointInstancer "PI" {{
    point3f[] positions = [{", ".join(f"({k}, 0, 0)" for k in range(n))}]
    float3[] scales = [{", ".join(map(_vec, scales))}]
{extra}    int[] protoIndices = [{", ".join(["0"] * n)}]
    rel prototypes = </PI/Protos/Ball>
    def Xform "Protos" {{
{draw(transform_ops(False))}        def Sphere "Ball" {{
            double radius = 0.4
        }}
    }}
}}
''')
    return "".join(parts), animated


def _render_transforms(body: str, animated: bool, strict: bool) -> None:
    """Render one fuzzed stage (8 x 8, forward): 0 or 2, or for frames 1-3 also 5 (some frames
    failed: a frame with nothing left to draw); never 1, never a hang (SIGALRM after 60 s)."""
    with _sandbox() as (root, out):
        stage = write_stage(root, CUBE.replace('def Cube "Box" {\n}\n', "") + body)
        args = ["render", stage, "-p", "forward", "-o", out, "--res", "8x8"]
        args += ["--frames", "1:3"] if animated else []
        args += ["--strict"] if strict else []
        previous = signal.signal(signal.SIGALRM, _alarm)
        signal.alarm(60)
        try:
            result = _render(args)
        finally:
            signal.alarm(0)
            signal.signal(signal.SIGALRM, previous)
        if animated and result.exit_code == 5:
            event("exit 5")
            assert "Traceback" not in result.output and "internal error" not in result.output, \
                result.output
            return
        _check(result, root, out, {stage})


ZERO_SCALED = ('def Cube "P0" {\n    float3 xformOp:scale = (1, 0, 1)\n'
               '    uniform token[] xformOpOrder = ["xformOp:scale"]\n}\n')
ZERO_INSTANCE = ('def PointInstancer "PI" {\n    point3f[] positions = [(0, 0, 0), (1, 0, 0)]\n'
                 '    float3[] scales = [(0, 0, 0), (1, 1, 1)]\n    int[] protoIndices = [0, 0]\n'
                 '    rel prototypes = </PI/Ball>\n    def Sphere "Ball" {\n    }\n}\n')
ZERO_FRAME = ('def Mesh "P0" {\n    int[] faceVertexCounts = [3]\n    int[] faceVertexIndices = [0, 1, 2]\n'
              '    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n'
              '    float3 xformOp:scale.timeSamples = {1: (1, 1, 1), 2: (0, 0, 0), 3: (1, 1, 1)}\n'
              '    uniform token[] xformOpOrder = ["xformOp:scale"]\n}\n')


@settings(FUZZ, max_examples=_fuzz_examples(20))
@given(stage=transformed_stages(), strict=st.booleans())
@example(stage=(ZERO_SCALED, False), strict=False)  # each was exit 1 (LinAlgError) on main
@example(stage=(ZERO_INSTANCE, False), strict=False)
@example(stage=(ZERO_FRAME, True), strict=False)
def test_fuzzed_transforms(stage, strict):
    _render_transforms(*stage, strict)

