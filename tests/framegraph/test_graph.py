"""The render graph's contract: every registered pass reflects, allocates, runs and releases
without leaking a GL object; named instances, explicit and default wiring, culling, persistent
textures, pipeline inheritance, plugin passes, the strict binder and self-contained includes."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from helpers.gl import alive, track_gl_objects
from helpers.stages import DEFAULT_SCENE, REPO, small_lit_stage, write_stage

from usdrender.errors import InputError
from usdrender.output.images import channels_by_name
from usdrender.passes import REGISTRY
from usdrender.pipeline import Pipeline, load_pipeline

pytestmark = pytest.mark.gl

CHAIN = ["gbuffer", "ssao", "lighting", "ssr", "transparent", "bloom", "tonemap", "display", "fxaa"]
def _instance(type_name: str):
    cls = REGISTRY[type_name]
    if type_name != "glsl":
        return cls.example()
    params = cls.Params(shader="vignette.frag", uniforms={"strength": 0.5},
                        aov={"name": "glsl", "kind": "colour"})
    instance = cls(cls.resolve_files(params, REPO / "pipelines" / "examples"))
    instance.wired = {"source": "bloom"}
    return instance


def _chain_for(type_name: str) -> list[str]:
    if not _instance(type_name).reflect(None).aovs:  # shadow and dome maps: a consumer
        return ["gbuffer", "lighting"]
    if type_name == "forward":
        return ["forward"]
    if type_name in CHAIN:
        return CHAIN[: CHAIN.index(type_name) + 1]
    return [*CHAIN[:8], type_name]


@pytest.mark.parametrize("type_name", sorted(REGISTRY))
def test_every_pass_reflects_allocates_runs_and_releases(type_name):
    """Each pass type in a minimal chain at 16 x 16: its AOVs read back at the frame's size
    with their declared channels; releasing the graph frees every GL object the graph and the
    passes made (programs stay in the session's cache until it closes)."""
    from usdrender.gpu.context import create_context
    from usdrender.output.colour import ColourManager
    from usdrender.scene import resolve_time
    from usdrender.scene.camera import camera_data
    from usdrender.session import RenderSession

    ctx = create_context()
    made = track_gl_objects(ctx)
    session = RenderSession(ctx)
    stage = session.open_stage(str(DEFAULT_SCENE))
    scene = session.extract(resolve_time(stage, None))
    session.upload(scene)
    before = len(made)
    passes = [_instance(t) for t in _chain_for(type_name)]
    if type_name == "dome_visibility":  # added for a shading pass that occludes its domes
        passes[-1] = REGISTRY["lighting"](REGISTRY["lighting"].Params(dome_occlusion={"enable": True}))
    if type_name == "indirect_maps":  # added for a shading pass with indirect light
        passes[-1] = REGISTRY["lighting"](REGISTRY["lighting"].Params(indirect={"enable": True}))
    # a family (lightgroup_*) is named per scene, not asked for as such
    offered = [a.name for a in passes[-1].reflect(None).aovs if not a.name.endswith("*")]
    pipeline = Pipeline.build(passes, offered, resolution=(16, 16))
    colour = ColourManager(pipeline.spec.colour, tone_mapped=True)
    graph = session.graph(pipeline, (16, 16), colour, aovs=offered)
    graph.camera = camera_data(scene, 16, 16)
    timings = graph.execute()
    assert type_name in timings  # the pipeline adds the passes its shading passes require
    for name in offered:
        image = graph.read_aov(name)
        spec = graph.aov_spec(name)
        assert image.pixels.shape == (16, 16, len(spec.channels)) and np.isfinite(image.pixels).all()
    programs = {id(o) for o in session.kept_gl_objects()}
    session.release_graph(graph)
    leaked = [o for o in alive(made[before:]) if id(o) not in programs]
    assert leaked == [], f"{type_name} left {len(leaked)} GL objects: {leaked[:5]}"
    session.close()
    assert alive(made) == []
    ctx.release()


GOOD = """\
version: 1
resolution: [48, 27]
passes:
  - gbuffer: {}
  - ssao: {radius: 0.3}
  - {name: ao_wide, type: ssao, radius: 3.0}
  - lighting:
      ambient: [1, 1, 1]
      inputs: {occlusion: ao_wide}
  - tonemap: {}
  - display: {}
aovs: [ssao, ao_wide, lighting]
"""


def _write(tmp_path, text, name="p.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_one_pass_type_twice_as_named_instances(tmp_path, render_to):
    out, manifest = render_to(DEFAULT_SCENE, pipeline=str(_write(tmp_path, GOOD)))
    narrow = channels_by_name(out / "ssao.exr", ("ao",))
    wide = channels_by_name(out / "ao_wide.exr", ("ao",))
    assert narrow.mean() > wide.mean()  # the wider radius finds more occluders
    assert "ao_wide" in manifest["timings_ms"]["passes"]
    # the lighting reads the wide one: with it as the only occlusion, lighting changes with it
    out2, _ = render_to(DEFAULT_SCENE, pipeline=str(_write(tmp_path, GOOD)),
                        overrides=["ao_wide.radius=0.3"])
    assert np.allclose(channels_by_name(out2 / "ao_wide.exr", ("ao",)), narrow, atol=1e-3)
    lit = channels_by_name(out / "lighting.exr", ("R",))
    assert not np.allclose(channels_by_name(out2 / "lighting.exr", ("R",)), lit)


def test_a_removed_pass_is_bypassed_by_default_wiring(tmp_path, render_to):
    """tonemap reads the previous pass's image: without bloom it is transparent's, so
    beauty.exr equals transparent.exr."""
    path = _write(tmp_path, "extends: default\nremove: [bloom]\naovs: [transparent]\n")
    out, manifest = render_to(small_lit_stage(tmp_path), pipeline=str(path), resolution="48x27")
    assert "bloom" not in manifest["pipeline"]["passes"]
    beauty = channels_by_name(out / "beauty.exr", ("R", "G", "B", "A"))
    np.testing.assert_array_equal(beauty, channels_by_name(out / "transparent.exr", ("R", "G", "B", "A")))


def test_passes_nothing_reads_are_culled(tmp_path, render_to):
    path = _write(tmp_path, GOOD.replace("aovs: [ssao, ao_wide, lighting]", "aovs: [lighting]"))
    _, manifest = render_to(small_lit_stage(tmp_path), pipeline=str(path), resolution="48x27")
    assert manifest["pipeline"]["culled"] == ["ssao"]
    assert "ssao" not in manifest["timings_ms"]["passes"] and "ao_wide" in manifest["timings_ms"]["passes"]


@pytest.mark.parametrize("text, message", [
    (GOOD.replace("{name: ao_wide, type: ssao", "{name: ssao, type: ssao"),
     "p.yaml:6: passes[2]: pass instance 'ssao' appears twice"),
    (GOOD.replace("occlusion: ao_wide", "occlusion: nowhere"),
     "p.yaml:7: passes[3].lighting: pass lighting reads 'nowhere', which no earlier pass produces"),
    (GOOD.replace("inputs: {occlusion: ao_wide}", "inputs: {shadow: ao_wide}"),
     "pass lighting has no input port 'shadow' (ports: depth, normal_material"),
    (GOOD.replace("name: ao_wide", "name: ao-wide"),
     "p.yaml:6: passes[2].name: instance names are letters, digits and _"),
    (GOOD.replace("radius: 3.0}", "radius: -3.0}"),
     "p.yaml:6: passes[2].radius: input should be greater than 0 (got -3.0)"),
])
def test_wiring_and_instance_errors_name_file_line_and_key(tmp_path, text, message):
    with pytest.raises(InputError) as info:
        load_pipeline(str(_write(tmp_path, text)))
    assert message in str(info.value)


def test_every_wiring_error_is_reported_at_once(tmp_path):
    text = (GOOD.replace("inputs: {occlusion: ao_wide}", "inputs: {occlusion: nowhere, shadow: x}")
            .replace("  - tonemap: {}", "  - tonemap: {inputs: {source: gone}}")
            .replace("aovs: [ssao, ao_wide, lighting]", "aovs: [ssao]"))
    with pytest.raises(InputError) as info:
        load_pipeline(str(_write(tmp_path, text)))
    lines = [line.replace(f"{tmp_path}/", "") for line in str(info.value).splitlines()]
    assert [line.split(" (")[0] for line in lines] == [
        "p.yaml:7: passes[3].lighting: pass lighting has no input port 'shadow'",
        "p.yaml:7: passes[3].lighting: pass lighting reads 'nowhere', which no earlier pass "
        "produces; add a pass that produces it before lighting",
        "p.yaml:10: passes[4].tonemap: pass tonemap reads 'gone', which no earlier pass produces; "
        "add a pass that produces it before tonemap",
    ], lines


def test_extends_edits_passes_by_instance_name(tmp_path):
    base = load_pipeline("default")
    fxaa, quality = load_pipeline("fxaa"), load_pipeline("quality")
    assert [p.name for p in fxaa.passes] == [p.name for p in base.passes] + ["fxaa"]
    assert quality.spec.ssaa == 2 and quality.pass_named("ssao").params.method == "gtao"
    assert quality.pass_named("ssr").params.max_steps == 256
    assert quality.pass_named("ssr").params.thickness == base.pass_named("ssr").params.thickness
    for name in ("fxaa", "quality"):
        assert len((REPO / "pipelines" / f"{name}.yaml").read_text().splitlines()) <= 12
    child = _write(tmp_path, """\
        extends: default
        remove: [ssr]
        override:
          tonemap: {operator: agx}
        insert_before:
          tonemap:
            - {name: ao_again, type: ssao}
        colour: {view: Raw}
        """)
    p = load_pipeline(str(child))
    assert [x.name for x in p.passes] == [
        "gbuffer", "ssao", "shadows", "shadow_mask", "dome", "dome_visibility", "dome_occlusion",
        "indirect_maps", "lighting", "transparent", "ids", "motion", "bloom", "ao_again", "tonemap",
        "display"]
    assert p.pass_named("tonemap").params.operator == "agx"
    assert p.spec.colour.view == "Raw" and p.spec.colour.working_space == base.spec.colour.working_space
    rewired = _write(tmp_path, "extends: default\noverride:\n  lighting: {inputs: {occlusion: null}}\n",
                     "p4.yaml")
    assert load_pipeline(str(rewired)).pass_named("lighting").inputs == {"occlusion": None}
    grandchild = _write(tmp_path, "extends: p2.yaml\noverride:\n  ao_again: {radius: 2}\n", "p3.yaml")
    _write(tmp_path, child.read_text(), "p2.yaml")
    assert load_pipeline(str(grandchild)).pass_named("ao_again").params.radius == 2


@pytest.mark.parametrize("text, message", [
    ("extends: default\nremove: [blom]\n", "c.yaml:2: remove[0]: no pass instance named 'blom'"),
    ("extends: default\noverride:\n  ssao: {radius: -1}\n",
     "c.yaml:3: passes[1].ssao.radius: input should be greater than 0"),
    ("extends: default\noverride:\n  ssao: {raduis: 1}\n", "c.yaml:3: passes[1].ssao.raduis: unknown key"),
    ("extends: nosuch\n", "nosuch: no such pipeline file"),
    ("extends: c.yaml\n", "pipelines extend each other in a cycle"),
    ("remove: [ssao]\npasses: [{gbuffer: {}}]\n", "c.yaml:1: remove: only a pipeline that extends"),
    ("extends: default\npasses: [{gbuffer: {}}]\n", "c.yaml:2: passes: a pipeline that extends"),
])
def test_inheritance_errors_name_the_file_that_wrote_the_value(tmp_path, text, message):
    with pytest.raises(InputError) as info:
        load_pipeline(str(_write(tmp_path, text, "c.yaml")))
    assert message in str(info.value)


def test_errors_in_an_inherited_value_name_the_base_file(tmp_path):
    _write(tmp_path, GOOD.replace("radius: 0.3}", "radius: 0.3, blur_radius: 99}"), "base.yaml")
    with pytest.raises(InputError) as info:
        load_pipeline(str(_write(tmp_path, "extends: base.yaml\nssaa: 2\n", "child.yaml")))
    assert "base.yaml:5: passes[1].ssao.blur_radius: input should be less than or equal to 16" \
        in str(info.value)


def test_persistent_textures_survive_a_new_graph(tmp_path, monkeypatch):
    """A persistent texture keeps its contents across frames and across graphs of one session
    (a sweep rebuilds graphs); it is new only the first time."""
    plugin = tmp_path / "plugins"
    plugin.mkdir()
    (plugin / "frame_count.py").write_text(textwrap.dedent('''
        import numpy as np
        from usdrender.passes.base import (AovSpec, Input, Output, PassParams, Reflection,
                                           RenderPass, TextureFormat)

        class FrameCount(RenderPass):
            """Counts the frames it has seen in a persistent texture."""
            type_name = "frame_count"

            def reflect(self, features=None):
                fmt = TextureFormat(1, "f4")
                return Reflection(inputs=[Input("source")], outputs=[Output("out", fmt)],
                                  persistent={"count": fmt},
                                  aovs=[AovSpec("frame_count", ("n",), "data")])

            def execute(self, context):
                tex = context.texture("count")
                n = 0.0 if context.is_new("count") else float(context.read(tex)[0, 0, 0])
                tex.write(np.full(tex.size[::-1], n + 1.0, np.float32).tobytes())

            def read_aov(self, name, context):
                return context.read(context.texture("count"))
        '''))
    monkeypatch.setenv("USDRENDER_PASS_PATH", str(plugin))
    from usdrender.passes import load_plugins
    from usdrender.scene import resolve_time
    from usdrender.scene.camera import camera_data
    from usdrender.session import RenderSession

    load_plugins()
    pipeline = Pipeline.build([REGISTRY[t].example() for t in
                               ("gbuffer", "lighting", "frame_count")], ["frame_count"],
                              resolution=(8, 8))
    with RenderSession() as session:
        scene = session.extract(resolve_time(session.open_stage(str(DEFAULT_SCENE)), None))
        session.upload(scene)
        counts = []
        for _ in range(2):
            graph = session.graph(pipeline, (8, 8), aovs=["frame_count"])
            graph.camera = camera_data(scene, 8, 8)
            for _ in range(2):
                graph.execute()
                counts.append(float(graph.read_aov("frame_count").pixels[0, 0, 0]))
            session.release_graph(graph)
        assert counts == [1.0, 2.0, 3.0, 4.0]
        graph = session.graph(pipeline, (16, 8), aovs=["frame_count"])  # a new size: new texture
        graph.camera = camera_data(scene, 16, 8)
        graph.execute()
        assert float(graph.read_aov("frame_count").pixels[0, 0, 0]) == 1.0


VIGNETTE_PY = '''
from pathlib import Path

from pydantic import Field

from usdrender.passes.base import AovSpec, FullScreenPass, PassParams


class Vignette(FullScreenPass):
    """Darkens the frame towards its corners."""

    type_name = "vignette"
    shader = "vignette.frag"
    shader_root = Path(__file__).parent
    aov = AovSpec("vignette", ("R", "G", "B", "A"), "colour", description="the darkened image")

    class Params(PassParams):
        strength: float = Field(0.6, ge=0.0, le=1.0, description="darkening at the corners")
'''
VIGNETTE_FRAG = '''#version 430
#include "common/upsample.glsl"
uniform sampler2D u_source;
uniform float u_strength;
out vec4 out_color;

void main() {
    vec2 uv = gl_FragCoord.xy / vec2(textureSize(u_source, 0));
    float r2 = dot(uv - 0.5, uv - 0.5) * 2.0;  // 1 at the corners
    vec4 c = texelFetch(u_source, ivec2(gl_FragCoord.xy), 0);
    out_color = vec4(c.rgb * (1.0 - u_strength * r2), c.a);
}
'''


def test_a_new_post_pass_is_a_module_a_shader_and_a_yaml_line(tmp_path, monkeypatch, render_to):
    """A plugin pass from a temporary folder, found through $USDRENDER_PASS_PATH, inserted by
    one YAML line; its AOV matches the same maths in numpy, and its parameter takes --set."""
    plugins = tmp_path / "plugins"
    plugins.mkdir()
    (plugins / "vignette.py").write_text(VIGNETTE_PY)
    (plugins / "vignette.frag").write_text(VIGNETTE_FRAG)
    monkeypatch.setenv("USDRENDER_PASS_PATH", str(plugins))
    yaml_path = _write(tmp_path, "extends: default\ninsert_after:\n  bloom: [{vignette: {}}]\n"
                                 "aovs: [vignette]\n")
    stage = small_lit_stage(tmp_path)
    source = _render_without_vignette(render_to, stage)
    for strength in (0.6, 0.25):
        out, manifest = render_to(stage, pipeline=str(yaml_path), resolution="64x36",
                                  overrides=[f"vignette.strength={strength}"])
        assert manifest["pipeline"]["passes"][-3:] == ["vignette", "tonemap", "display"]
        got = channels_by_name(out / "vignette.exr", ("R", "G", "B"))
        beauty = channels_by_name(out / "beauty.exr", ("R", "G", "B"))
        np.testing.assert_array_equal(got, beauty)  # tonemap reads the vignette's image
        h, w = got.shape[:2]
        ys, xs = np.mgrid[0:h, 0:w]
        uv = np.stack([(xs + 0.5) / w, 1.0 - (ys + 0.5) / h], -1)  # GL's origin is bottom-left
        r2 = ((uv - 0.5) ** 2).sum(-1) * 2.0
        expected = source * (1.0 - strength * r2)[..., None]
        np.testing.assert_allclose(got, expected, rtol=2e-3, atol=2e-3)
    assert "vignette" in subprocess.run([sys.executable, "-m", "usdrender", "passes"],
                                        capture_output=True, text=True, timeout=120,
                                        env={**__import__("os").environ}).stdout


def _render_without_vignette(render_to, stage):
    out, _ = render_to(stage, pipeline="default", resolution="64x36", overrides=["aovs=[bloom]"])
    return channels_by_name(out / "beauty.exr", ("R", "G", "B"))


def test_a_plugin_that_fails_to_load_is_an_input_error(tmp_path, monkeypatch):
    (tmp_path / "broken.py").write_text("raise ValueError('nope')\n")
    monkeypatch.setenv("USDRENDER_PASS_PATH", str(tmp_path))
    with pytest.raises(InputError, match=r"broken\.py: cannot load pass plugin \(ValueError: nope\)"):
        load_pipeline("default")


def test_validating_a_pipeline_loads_neither_gl_nor_usd():
    code = ("import sys; from usdrender.pipeline import load_pipeline; "
            "p = load_pipeline('quality'); p.wire(); import usdrender.scene.types; "
            "import usdrender.catalog as c; c.markdown(); "
            "print(sorted(m for m in ('moderngl', 'pxr', 'PyOpenColorIO') if m in sys.modules))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"


# ---- the binder and shader sources ---------------------------------------------------------------

@pytest.fixture(scope="module")
def programs():
    from usdrender.gpu.context import create_context
    from usdrender.gpu.shaders import ProgramCache

    ctx = create_context()
    cache = ProgramCache(ctx)
    yield cache
    cache.release()
    ctx.release()


def test_binder_gives_each_sampler_its_own_unit_and_refuses_unknown_names(programs, monkeypatch):
    from usdrender import log
    from usdrender.gpu.binder import BindError

    prog = programs.program("fullscreen.vert", "lighting_lists.frag",
                            {"TILE_SIZE": 16, "SLICES": 1, "VOLUMES": 0, "COUNT_ONLY": 0,
                             "FLOOR": 0, "REFINED": 0})
    units = [prog.units[n] + i for n in prog.units for i in range(max(prog[n].array_length, 1))]
    assert len(units) == len(set(units)) and {"u_depth", "u_normal_material"} <= set(prog.units)
    prog.set("u_light_cutoff", 0.5)  # declared and used
    prog.set("u_shininess", 8.0)  # declared, optimized away: silently skipped
    with pytest.raises(BindError, match="lighting_lists.frag: no uniform 'u_light_cutof'"):
        prog.set("u_light_cutof", 0.5)
    with pytest.raises(BindError, match="no uniform 'u_dpeth'"):
        prog.texture("u_dpeth", None)
    with pytest.raises(BindError, match="storage block 'Lites' has no binding"):
        prog.buffer("Lites", None)
    prog.strict = False
    log.take_warnings()
    prog.set("u_light_cutof", 0.5)
    prog.set("u_light_cutof", 0.5)
    assert log.take_warnings() == ["lighting_lists.frag: no uniform 'u_light_cutof' in the shader"]
    prog.strict = True


def test_light_textures_bind_by_name_where_their_includes_are(programs, tmp_path):
    """The LTC table goes to every program with ltc.glsl (brdf.glsl brings it), the IES and
    RectLight arrays only to those with area_lights.glsl: elsewhere the strict binder would
    refuse their names."""
    from types import SimpleNamespace

    from usdrender.gpu.light_textures import LightTextures
    from usdrender.scene.types import RECT, Light, LightSet

    (tmp_path / "brdf_only.frag").write_text(
        '#version 430\n#include "common/brdf.glsl"\nout vec4 c;\nvoid main() {\n'
        "    Lobe l = ltc_lobe(vec3(0.0, 0.0, 1.0), vec3(0.0, 0.6, 0.8), 0.8, 0.5);\n"
        "    c = vec4(u_area_lights ? l.ab : vec2(0.0), 0.0, 1.0);\n}\n")
    (tmp_path / "area.frag").write_text(
        '#version 430\n#include "common/area_lights.glsl"\nout vec4 c;\nvoid main() {\n'
        "    vec3 x = vec3(1.0, 0.0, 0.0), y = vec3(0.0, 1.0, 0.0), z = vec3(0.0, 0.0, -1.0);\n"
        "    c = vec4(rect_texture(0.0, z, z, x, y), 1.0);\n}\n")
    rect = Light("/Rect", RECT, (1.0, 1.0, 1.0), 1.0, axis_u=(0.5, 0.0, 0.0), axis_v=(0.0, 0.5, 0.0))
    textures = LightTextures(programs.ctx)
    try:
        textures.prepare(SimpleNamespace(lights=LightSet.from_lights([rect]), ies_profiles=[],
                                         light_textures=[]))
        brdf = programs.program("geometry.vert", "brdf_only.frag", root=tmp_path)
        assert brdf.includes("common/ltc.glsl") and not brdf.includes("common/area_lights.glsl")
        textures.bind(brdf)
        assert brdf["u_area_lights"].value and "u_ltc" in brdf.units
        area = programs.program("geometry.vert", "area.frag", root=tmp_path)
        textures.bind(area)
        assert "u_light_textures" in area.units
        assert tuple(area["u_light_texture_size"].value) == textures.rect_size
    finally:
        textures.release()


def test_programs_are_cached_by_source_and_defines(programs):
    a = programs.program("fullscreen.vert", "tonemap.frag")
    assert programs.program("fullscreen.vert", "tonemap.frag") is a
    assert programs.program("fullscreen.vert", "tonemap.frag", {"UNUSED": 1}) is not a


def test_storage_bindings_come_from_one_table():
    from usdrender.gpu.binder import BUFFER_BINDINGS
    from usdrender.gpu.shaders import ShaderSource

    text = ShaderSource("light_cull.comp", {"TILE_SIZE": 16, "SLICES": 1, "COUNT_PASS": 1}).text
    assert "#define BINDING_CELL_LIGHTS 5\n" in text and BUFFER_BINDINGS["CellLights"] == 5
    sources = "".join(p.read_text() for p in (REPO / "shaders").rglob("*.*"))
    assert "binding = BINDING_LIGHTS" in sources
    import re

    assert not re.search(r"binding\s*=\s*\d", sources)  # no number chosen by hand


COMMON = sorted(p.name for p in (REPO / "shaders" / "common").glob("*.glsl"))


@pytest.mark.parametrize("include", COMMON)
def test_every_include_compiles_on_its_own(programs, tmp_path, include):
    """An include brings what it needs: a fragment shader of just `#include` compiles."""
    (tmp_path / "only.frag").write_text(f'#version 430\n#include "common/{include}"\n'
                                        "out vec4 c;\nvoid main() { c = vec4(0.0); }\n")
    programs.program("geometry.vert", "only.frag", root=tmp_path)


# ---- the pass listing, the schema and the docs ---------------------------------------------------

def _cli(*args):
    from typer.testing import CliRunner

    from usdrender.cli import app

    return CliRunner().invoke(app, list(args))


def test_passes_lists_ports_aovs_and_parameters():
    result = _cli("passes", "--json")
    assert result.exit_code == 0
    entries = {e["type"]: e for e in json.loads(result.output)}
    assert set(entries) >= set(CHAIN) | {"forward"}
    ssao = entries["ssao"]
    assert [p["name"] for p in ssao["inputs"]] == ["depth", "normal_material"]
    radius = next(p for p in ssao["parameters"] if p["name"] == "radius")
    assert radius == {"name": "radius", "type": "float", "default": 0.5, "range": "> 0, <= 1000",
                      "description": "world units"}
    assert entries["display"]["aovs"][0]["file"] == "beauty.png"
    assert "radius: float = 0.5 (> 0, <= 1000)  world units" in _cli("passes").output


def test_docs_pass_tables_are_generated_and_current():
    from usdrender.catalog import aov_table, markdown

    docs = (REPO / "docs" / "passes.md").read_text()
    assert markdown(builtin_only=True) in docs, \
        "docs/passes.md is stale: run `usdrender passes --markdown --builtin-only`"
    readme = (REPO / "README.md").read_text()
    assert aov_table() in readme, "README's AOV table is stale: `usdrender passes --markdown`"


def test_schema_validates_every_built_in_pipeline():
    import jsonschema
    import yaml

    schema = json.loads(_cli("schema").output)
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    for path in sorted((REPO / "pipelines").glob("*.yaml")):
        errors = list(validator.iter_errors(yaml.safe_load(path.read_text())))
        assert errors == [], f"{path.name}: {errors[0].message}"
    bad = {"passes": [{"ssao": {"radius": "wide"}}]}
    assert list(validator.iter_errors(bad))
    assert list(validator.iter_errors({"passes": [{"name": "x", "type": "ssao", "radiu": 1}]}))


def test_scene_types_import_without_usd():
    result = subprocess.run([sys.executable, "-c", "import sys, usdrender.scene.types, "
                             "usdrender.scene; print('pxr' in sys.modules)"],
                            capture_output=True, text=True, timeout=60)
    assert result.stdout.strip() == "False", result.stderr


def test_default_scene_stage_helper_still_renders(tmp_path, render_to):
    """The wiring keeps a pipeline of only gbuffer and lighting working (no tonemap: no
    beauty, no display)."""
    stage = write_stage(tmp_path, 'def Sphere "S" {}\ndef DistantLight "L" {}\n')
    path = _write(tmp_path, "passes: [{gbuffer: {}}, {lighting: {}}]\naovs: [lighting]\n")
    out, manifest = render_to(stage, pipeline=str(path), resolution="16x16")
    assert sorted(f["file"] for f in manifest["files"]) == ["lighting.exr", "render.json"]
