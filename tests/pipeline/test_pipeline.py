"""YAML pipeline validation, without GL: every error names the file, line, key and expectation."""

import textwrap
from pathlib import Path

import pytest

from usdrender.errors import InputError
from usdrender.pipeline import load_pipeline

GOOD = """\
version: 1
resolution: [64, 32]
passes:
  - gbuffer: {}
  - lighting:
      shading_model: preview_surface
  - tonemap:
      exposure: 0.5
  - display: {}
aovs: [depth, normal]
"""


def _write(tmp_path, text, name="p.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return str(path)


def _error(tmp_path, text, overrides=(), resolution=None) -> str:
    with pytest.raises(InputError) as info:
        load_pipeline(_write(tmp_path, text), list(overrides), resolution)
    message = str(info.value)
    assert "\n" not in message
    return message


BUILTIN = sorted(p.stem for p in (Path(__file__).parents[2] / "pipelines").glob("*.yaml"))


@pytest.mark.parametrize("name", BUILTIN)
def test_builtin_pipelines_load(name):
    pipeline = load_pipeline(name)
    assert pipeline.passes[-1].type_name in ("display", "fxaa")
    assert pipeline.digest.startswith("sha256:")


def test_the_neutral_pipeline_is_forward_without_effects_or_tone_curve():
    neutral, forward = load_pipeline("neutral"), load_pipeline("forward")
    assert [p.type_name for p in neutral.passes] == [p.type_name for p in forward.passes]
    assert neutral.pass_named("forward").params.ambient == (0.02, 0.02, 0.02)
    assert neutral.pass_named("transparent").params.ambient == (0.02, 0.02, 0.02)
    assert neutral.pass_named("tonemap").params.operator == "none"
    assert neutral.spec.colour.view == "Un-tone-mapped"
    # usdrecord's Storm draws no shadows from the stage's lights
    assert not neutral.pass_named("forward").params.shadows.enable
    assert not neutral.pass_named("transparent").params.shadows.enable


def test_good_file_and_overrides(tmp_path):
    p = load_pipeline(_write(tmp_path, GOOD), ["lighting.shading_model=blinn_phong",
                                               "tonemap.exposure=-2", "colour.view=Raw"], "320x200")
    assert p.pass_named("lighting").params.shading_model == "blinn_phong"
    assert p.pass_named("tonemap").params.exposure == -2.0
    assert p.spec.colour.view == "Raw"
    assert p.spec.resolution == (320, 200)
    assert p.digest != load_pipeline(_write(tmp_path, GOOD)).digest


def test_unknown_pass_names_file_line(tmp_path):
    msg = _error(tmp_path, GOOD.replace("  - display: {}", "  - dispaly: {}"))
    from usdrender.passes import REGISTRY

    assert msg.endswith("p.yaml:9: passes[3].dispaly: unknown pass (known passes: "
                        f"{', '.join(sorted(REGISTRY))})")
    assert {"display", "forward", "gbuffer", "lighting", "tonemap"} <= set(REGISTRY)


def test_unknown_key(tmp_path):
    msg = _error(tmp_path, GOOD.replace("shading_model: preview_surface", "shading: x"))
    assert "p.yaml:6: passes[1].lighting.shading: unknown key for pass lighting" in msg
    assert "shading_model" in msg
    msg = _error(tmp_path, GOOD + "colr: {}\n")
    assert "p.yaml:11: colr: unknown key" in msg


def test_wrong_type_and_range(tmp_path):
    msg = _error(tmp_path, GOOD.replace("exposure: 0.5", "exposure: bright"))
    assert "p.yaml:8: passes[2].tonemap.exposure:" in msg and "'bright'" in msg
    msg = _error(tmp_path, GOOD.replace("exposure: 0.5", "exposure: 100"))
    assert "passes[2].tonemap.exposure: input should be less than or equal to 32" in msg
    msg = _error(tmp_path, GOOD.replace("shading_model: preview_surface", "shading_model: phong"))
    assert "p.yaml:6: passes[1].lighting.shading_model: input should be 'preview_surface' or " \
           "'blinn_phong' (got 'phong')" in msg


@pytest.mark.parametrize("res", ["[0, 10]", "[20000, 10]", "'12by9'", "[10]"])
def test_bad_resolution(tmp_path, res):
    msg = _error(tmp_path, GOOD.replace("[64, 32]", res))
    assert msg.split(": ")[1] == "resolution" and "p.yaml:2" in msg


def test_default_pipeline_is_the_full_chain():
    pipeline = load_pipeline("default")
    assert [p.type_name for p in pipeline.passes if not p.added] == [
        "gbuffer", "ssao", "lighting", "ssr", "transparent", "ids", "motion", "bloom", "tonemap",
        "display"]
    # the shadow, dome, dome visibility and indirect maps the shading passes read, added before
    # the first of them, the lighting's shadow mask and its domes' visibility resolved at half
    # resolution; transparent's dome_occlusion and indirect are lighting's, so it shares their maps
    assert [p.type_name for p in pipeline.passes] == [
        "gbuffer", "ssao", "shadows", "shadow_mask", "dome", "dome_visibility", "dome_occlusion",
        "indirect_maps", "lighting", "ssr", "transparent", "ids", "motion", "bloom", "tonemap", "display"]
    assert {"ssao", "ssr", "bloom"} <= set(pipeline.spec.aovs)


def test_input_without_producer_names_both_passes(tmp_path):
    msg = _error(tmp_path, GOOD.replace("  - gbuffer: {}\n", ""))
    assert "passes[0].lighting: pass lighting reads 'gbuffer.depth', which no earlier pass " \
           "produces; add a pass that produces it (gbuffer) before lighting" in msg
    swapped = GOOD.replace("  - gbuffer: {}\n  - lighting:\n      shading_model: preview_surface\n",
                           "  - lighting:\n      shading_model: preview_surface\n  - gbuffer: {}\n")
    msg = _error(tmp_path, swapped)
    assert "pass gbuffer produces it later, move it before lighting" in msg


def test_unknown_aov(tmp_path):
    msg = _error(tmp_path, GOOD.replace("[depth, normal]", "[depth, nromal]"))
    assert "p.yaml:10: aovs[1]: no pass in this pipeline writes AOV 'nromal'" in msg


def test_invalid_yaml_names_line(tmp_path):
    msg = _error(tmp_path, GOOD.replace("  - display: {}", "  - display: {\n"))
    assert "invalid YAML" in msg and "p.yaml:" in msg


def test_not_a_mapping_and_missing_passes(tmp_path):
    assert "a pipeline file is a YAML mapping" in _error(tmp_path, "- just\n- a list\n")
    assert "passes: required key is missing" in _error(tmp_path, "version: 1\n")


def test_missing_pipeline_file():
    with pytest.raises(InputError, match="nope.yaml: no such pipeline file"):
        load_pipeline("nope.yaml")


@pytest.mark.parametrize("override, expected", [
    ("lighting.shading_model=phong", "--set lighting.shading_model=phong: input should be"),
    ("lighting.nokey=1", "--set lighting.nokey=1: unknown key for pass lighting"),
    ("tonemap.exposure=abc", "--set tonemap.exposure=abc: input should be a valid number"),
    ("forward.shading_model=x", "--set forward.shading_model=x: pass 'forward' is not in this "
                                "pipeline"),
    ("shadows.enable=false", "--set shadows.enable=false: pass 'shadows' is not in this pipeline "
                             "(passes: gbuffer, lighting, tonemap, display); the pipeline adds it "
                             "for other passes: set lighting.shadows.*"),
    ("nosuch.key=1", "--set nosuch.key=1: 'nosuch' is neither a pass of this pipeline"),
    ("lighting=1", "--set lighting=1: expected PASS.KEY=VALUE"),
    ("justtext", "--set justtext: expected KEY=VALUE"),
    ("colour.nokey=1", "--set colour.nokey=1: unknown key"),
])
def test_bad_overrides_are_validated_like_the_file(tmp_path, override, expected):
    assert expected in _error(tmp_path, GOOD, [override])


def test_bad_res_flag(tmp_path):
    assert _error(tmp_path, GOOD, resolution="0x0").startswith("--res 0x0: each side must be")
