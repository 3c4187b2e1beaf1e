"""Pipelines as a user gets them wrong, through the command line: exit 2, each error naming the
file, line and key and what would have been valid. No GL: they fail before any context."""

from __future__ import annotations

import textwrap

import pytest
from helpers.stages import DEFAULT_SCENE
from typer.testing import CliRunner

from usdrender.cli import app
from usdrender.errors import InputError
from usdrender.pipeline import load_pipeline

GOOD = """\
version: 1
resolution: [64, 32]
ssaa: 1
passes:
  - gbuffer: {}
  - ssao: {samples: 8}
  - lighting:
      ambient: [0.1, 0.1, 0.1]
      shadows: {budget: 2}
  - tonemap: {exposure: 0.5}
  - display: {}
aovs: [depth, ssao]
"""


def _render(tmp_path, text: str, *args):
    path = tmp_path / "p.yaml"
    path.write_text(textwrap.dedent(text))
    return CliRunner().invoke(app, ["render", str(DEFAULT_SCENE), "-p", str(path), "-o",
                                    str(tmp_path / "out"), *args])


def _errors(result) -> list[str]:
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    return [" ".join(line.split()) for line in result.output.splitlines() if line.strip()]


# ---- a boolean is not a number ------------------------------------------------------------------

@pytest.mark.parametrize("old, new, message", [
    ("samples: 8", "samples: true",
     "p.yaml:6: passes[1].ssao.samples: expected an integer, not a boolean (got true)"),
    ("exposure: 0.5", "exposure: false",
     "p.yaml:10: passes[3].tonemap.exposure: expected a number, not a boolean (got false)"),
    ("ambient: [0.1, 0.1, 0.1]", "ambient: [0.1, true, 0.1]",
     "p.yaml:8: passes[2].lighting.ambient: [1]: expected a number, not a boolean (got true)"),
    ("budget: 2", "budget: yes",  # YAML 1.1: yes is true
     "p.yaml:9: passes[2].lighting.shadows: budget: expected an integer, not a boolean (got true)"),
    ("  - gbuffer: {}\n", "  - gbuffer: {}\n  - shadows: {budget: true}\n",
     "p.yaml:6: passes[1].shadows.budget: expected an integer, not a boolean (got true)"),
    ("ssaa: 1", "ssaa: true", "p.yaml:3: ssaa: expected an integer, not a boolean (got true)"),
])
def test_a_boolean_where_a_number_belongs_is_exit_2(tmp_path, old, new, message):
    assert old in GOOD
    errors = _errors(_render(tmp_path, GOOD.replace(old, new)))
    assert errors == [f"error: {tmp_path}/{message}"]


def test_a_boolean_from_set_is_refused_and_booleans_still_set_booleans(tmp_path):
    errors = _errors(_render(tmp_path, GOOD, "--set", "ssao.samples=true"))
    assert errors == ["error: --set ssao.samples=true: expected an integer, not a boolean (got true)"]
    pipeline = load_pipeline(str(tmp_path / "p.yaml"), ["ssao.half_resolution=false",
                                                        "lighting.shadows.enable=false"])
    assert pipeline.pass_named("ssao").params.half_resolution is False
    assert pipeline.pass_named("lighting").params.shadows.enable is False


# ---- extends: a deep chain is allowed, a cycle is a cycle ---------------------------------------

def _chain(tmp_path, n: int, last: str = "extends: default\n") -> str:
    """p0.yaml extends p1.yaml ... extends p{n-1}.yaml, which ``last`` ends: n files."""
    for i in range(n - 1):
        (tmp_path / f"p{i}.yaml").write_text(f"extends: p{i + 1}.yaml\n")
    (tmp_path / f"p{n - 1}.yaml").write_text(last)
    return str(tmp_path / "p0.yaml")


def test_an_extends_chain_of_32_files_loads_and_33_is_refused_naming_the_depth(tmp_path):
    # 31 files and the built-in default the last extends: 32 pipelines
    assert load_pipeline(_chain(tmp_path, 31)).pass_named("ssao") is not None
    errors = _errors(CliRunner().invoke(app, ["render", str(DEFAULT_SCENE), "-p",
                                              _chain(tmp_path, 32), "-o", str(tmp_path / "o")]))
    assert errors == [f"error: {tmp_path}/p31.yaml:1: extends: default: more than 32 pipelines "
                      "extend one another from p0.yaml; at most 32 may"]


def test_an_extends_cycle_is_named_as_one(tmp_path):
    path = _chain(tmp_path, 3, "extends: p1.yaml\n")
    errors = _errors(CliRunner().invoke(app, ["render", str(DEFAULT_SCENE), "-p", path, "-o",
                                              str(tmp_path / "o")]))
    assert errors == [f"error: {tmp_path}/p2.yaml:1: extends: p1.yaml: pipelines extend each other "
                      "in a cycle (p1.yaml extends p2.yaml extends p1.yaml)"]
    (tmp_path / "self.yaml").write_text("extends: self.yaml\n")
    with pytest.raises(InputError, match=r"self\.yaml:1: extends: self\.yaml: pipelines extend each "
                                         r"other in a cycle \(self\.yaml extends self\.yaml\)"):
        load_pipeline(str(tmp_path / "self.yaml"))


# ---- every error of the file at once, one per line ----------------------------------------------

def test_every_error_of_a_file_is_reported_at_once_in_the_order_of_the_file(tmp_path):
    text = (GOOD.replace("samples: 8", "sampels: 8").replace("exposure: 0.5", "exposure: bright")
            .replace("ssaa: 1", "ssaa: 9") + "colr: {}\n")
    errors = _errors(_render(tmp_path, text))
    p = tmp_path / "p.yaml"
    assert errors[0].startswith(f"error: {p}:3: ssaa: input should be less than or equal to 4")
    assert errors[1].startswith(f"{p}:6: passes[1].ssao.sampels: unknown key for pass ssao (keys: "
                                "method, radius, bias, samples,")
    assert errors[2].startswith(f"{p}:10: passes[3].tonemap.exposure: input should be a valid "
                                "number") and "'bright'" in errors[2]
    assert errors[3] == (f"{p}:13: colr: unknown key (keys: version, resolution, ssaa, passes, aovs, "
                         "colour, output)")
    assert len(errors) == 4


def test_every_misnamed_instance_of_an_extending_file_is_reported(tmp_path):
    errors = _errors(_render(tmp_path, """\
        extends: default
        remove: [sssr]
        override:
          tonemapp: {exposure: 1}
          bloom: {strength: 0.1}
        """))
    p = tmp_path / "p.yaml"
    assert errors[0].startswith(f"error: {p}:2: remove[0]: no pass instance named 'sssr' in the "
                                "pipeline it extends (instances: gbuffer, ssao, lighting, ssr,")
    assert errors[1].startswith(f"{p}:4: override.tonemapp: no pass instance named 'tonemapp'")
    assert len(errors) == 2


def test_wiring_and_aovs_are_checked_once_the_passes_are_valid_and_aovs_all_reported(tmp_path):
    text = GOOD.replace("aovs: [depth, ssao]", "aovs: [depth, nromal, sao]")
    twice = text.replace("  - display: {}\n", "  - display: {}\n  - {name: lighting, type: ssao}\n")
    errors = _errors(_render(tmp_path, twice))
    assert len(errors) == 1 and "passes[5]: pass instance 'lighting' appears twice" in errors[0]
    errors = [e.removeprefix("error: ") for e in _errors(_render(tmp_path, text))]
    assert [e.split(": ", 2)[1] for e in errors] == ["aovs[1]", "aovs[2]"]
    assert "no pass in this pipeline writes AOV 'sao' (available: albedo," in errors[1]


def test_a_file_of_many_errors_lists_the_first_50(tmp_path):
    junk = "".join(f"  - tonemap: {{exposur{i}: 1}}\n" for i in range(60))
    errors = _errors(_render(tmp_path, GOOD.replace("  - display: {}\n", junk + "  - display: {}\n")))
    assert len(errors) == 51 and errors[-1] == "(and 10 more errors)"
    assert errors[49].startswith(f"{tmp_path}/p.yaml:60: passes[53].tonemap.exposur49: unknown key")


@pytest.mark.parametrize("shading_pass", ["lighting", "forward", "transparent"])
def test_an_unknown_quality_is_exit_2_naming_the_key_and_the_choices(tmp_path, shading_pass):
    passes = {"lighting": "  - gbuffer: {}\n  - lighting: {quality: best}\n",
              "forward": "  - forward: {quality: best}\n",
              "transparent": "  - gbuffer: {}\n  - lighting: {}\n  - transparent: {quality: best}\n"}
    text = f"version: 1\nresolution: [16, 16]\npasses:\n{passes[shading_pass]}  - display: {{}}\n"
    errors = _errors(_render(tmp_path, text))
    line = next(e for e in errors if f"{shading_pass}.quality" in e)
    assert "best" in line and "'fast'" in line and "'reference'" in line, errors
