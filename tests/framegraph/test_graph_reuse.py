"""A sweep's graph kept from one render to the next (usdrender/framegraph/reuse.py): the passes a
change does not reach are skipped, and every AOV, stat and NaN count is what a graph built for
the render gives; a change of the graph's shape (formats, size) builds a new graph, a change of
the camera runs every pass again; adopting and releasing leaks no GL object."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from helpers.gl import alive, track_gl_objects
from helpers.stages import nan_emissive_stage, small_lit_stage

from usdrender.pipeline import load_pipeline
from usdrender.render import RenderRequest
from usdrender.session import RenderSession
from usdrender.sweep.parallel import render_one

pytestmark = pytest.mark.gl
RES = "64x36"
# the default pipeline's passes with the shadow, shadow mask, dome, dome visibility, dome
# occlusion and indirect maps passes it adds before lighting
CHAIN = ["gbuffer", "ssao", "shadows", "shadow_mask", "dome", "dome_visibility", "dome_occlusion",
         "indirect_maps", "lighting", "ssr", "transparent", "bloom", "tonemap", "display"]


STAGE: dict = {}  # the stage the renders default to (small: the mechanics are the point)


@pytest.fixture(scope="module", autouse=True)
def _small_stage(tmp_path_factory):
    STAGE["path"] = small_lit_stage(tmp_path_factory.mktemp("stage"))


def _render(session, folder, sets=(), resolution=RES, **options):
    """One render in ``session``, as a sweep's variant: (frame, render.json)."""
    request = RenderRequest(stage=str(options.pop("stage", STAGE["path"])), outdir=str(folder),
                            resolution=resolution, overrides=list(sets), **options)
    _, frame, manifest, _ = render_one(session, request)
    return frame, manifest


@pytest.fixture
def sessions():
    """A session that reuses graphs and one that builds a graph per render, on one context
    (GL objects belong to the context that is current when they are used)."""
    from usdrender.gpu.context import create_context

    ctx = create_context()
    reusing, fresh = RenderSession(ctx), RenderSession(ctx)
    reusing.reuse_graphs = True
    yield reusing, fresh
    reusing.close()
    fresh.close()
    ctx.release()


def _stats(manifest) -> str:
    """render.json's stats without their timings (which differ from run to run)."""
    def strip(value):
        return {k: v for k, v in value.items() if not k.endswith("ms")} if isinstance(value, dict) else value
    return json.dumps({k: strip(v) for k, v in manifest["stats"].items()})


def _assert_same(got, expected) -> None:
    (a, ma), (b, mb) = got, expected
    assert [f.name for f in a.files] == [f.name for f in b.files]
    for x, y in zip(a.files, b.files, strict=True):
        np.testing.assert_array_equal(x.pixels, y.pixels, err_msg=x.name)
    assert _stats(ma) == _stats(mb)


# each render's --set values, and the passes whose results stand from the render before it
STEPS = [
    ((), []),
    (("ssr.max_steps=16",), CHAIN[:9]),
    # none of these reads ssao
    (("ssr.max_steps=16", "ssao.radius=2"),
     ["gbuffer", "shadows", "shadow_mask", "dome", "dome_visibility", "dome_occlusion", "indirect_maps"]),
    (("ssr.max_steps=16", "ssao.radius=2", "bloom.intensity=0.5"), CHAIN[:11]),
    (("ssr.max_steps=16", "ssao.radius=2", "bloom.intensity=0.5"), CHAIN),
    (("ssr.max_steps=16", "ssao.radius=2", "tonemap.exposure=1"), CHAIN[:11]),
]


def test_a_reused_graph_renders_what_a_graph_built_for_each_render_renders(tmp_path, sessions):
    reusing, fresh = sessions
    for i, (sets, standing) in enumerate(STEPS):
        got = _render(reusing, tmp_path / f"r{i}", sets)
        _assert_same(got, _render(fresh, tmp_path / f"f{i}", sets))
        assert got[1].get("reused_passes", []) == standing, sets
        assert list(got[1]["timings_ms"]["passes"]) == [p for p in CHAIN if p not in standing]
    assert reusing._parked.adoptions == len(STEPS) - 1


def test_without_reusing_results_the_adopted_graph_runs_every_pass(tmp_path, sessions):
    reusing, fresh = sessions
    reusing.reuse_results = False
    for i, (sets, _) in enumerate(STEPS[:3]):
        got = _render(reusing, tmp_path / f"r{i}", sets)
        _assert_same(got, _render(fresh, tmp_path / f"f{i}", sets))
        assert "reused_passes" not in got[1] and list(got[1]["timings_ms"]["passes"]) == CHAIN
    assert reusing._parked.adoptions == 2 and reusing.graphs_built == 1


FRAMED = """\
extends: default
insert_after:
  bloom:
    - name: framed
      type: glsl
      shader: framed.frag
      inputs: {source: bloom}
      outputs: {out: {format: rgba16f}}
      uniforms: {gain: 1.0}
      aov: {name: framed, kind: colour}
aovs: [framed]
"""
FRAMED_FRAG = """\
#version 430
uniform sampler2D u_source;
uniform int u_frame;
uniform float u_gain;
out vec4 out_color;
void main() {
    out_color = u_gain * texelFetch(u_source, ivec2(gl_FragCoord.xy), 0) + vec4(float(u_frame));
}
"""


def test_a_pass_that_runs_again_is_set_up_for_the_render(tmp_path, sessions):
    """A user pass whose parameters did not change runs again when SSR before it changed: as
    in a graph built for the render, its u_frame (the runs since set-up) is 0."""
    reusing, fresh = sessions
    (tmp_path / "framed.frag").write_text(FRAMED_FRAG)
    (tmp_path / "framed.yaml").write_text(FRAMED)
    options = {"pipeline": str(tmp_path / "framed.yaml")}
    for i, sets in enumerate([(), ("ssr.max_steps=16",), ("ssr.max_steps=16", "framed.gain=2")]):
        got = _render(reusing, tmp_path / f"r{i}", sets, **options)
        assert "framed" in got[1]["timings_ms"]["passes"]
        _assert_same(got, _render(fresh, tmp_path / f"f{i}", sets, **options))


def test_a_skipped_pass_still_counts_its_nans(tmp_path, sessions):
    """The lighting pass turns a texture's NaNs into 0 and counts them; a render that changes
    only the tone map skips it, and reports the same count as a render of its own."""
    stage = nan_emissive_stage(tmp_path)
    options = {"stage": stage, "resolution": "32x32", "pipeline": "deferred_basic"}
    reusing, fresh = sessions
    first = _render(reusing, tmp_path / "first", **options)
    got = _render(reusing, tmp_path / "second", ["tonemap.exposure=1"], **options)
    assert got[1]["reused_passes"] == ["gbuffer", "shadows", "shadow_mask", "dome", "lighting"]
    assert got[1]["stats"]["nonfinite_pixels"] == first[1]["stats"]["nonfinite_pixels"] > 100
    _assert_same(got, _render(fresh, tmp_path / "alone", ["tonemap.exposure=1"], **options))


@pytest.mark.parametrize("sets, resolution", [
    (("ssao.half_resolution=false",), RES),  # the AO textures change size
    (("ssr.half_resolution=false",), RES),  # and the traced ones
    ((), "48x27"),
])
def test_a_change_of_shape_builds_a_new_graph(tmp_path, sessions, sets, resolution):
    reusing, fresh = sessions
    _render(reusing, tmp_path / "first")
    first = reusing._parked
    got = _render(reusing, tmp_path / "second", sets, resolution)
    assert reusing._parked is not first and first.adoptions == 0
    assert "reused_passes" not in got[1]
    _assert_same(got, _render(fresh, tmp_path / "alone", sets, resolution))


def test_another_camera_runs_every_pass_again(tmp_path):
    """The camera is part of the frame: the graph is adopted, but no result stands."""
    with RenderSession() as reusing:
        reusing.reuse_graphs = True
        _render(reusing, tmp_path / "first")
        parked = reusing._parked
        pipeline = load_pipeline(None, [], RES)
        graph = reusing.graph(pipeline, parked.size, parked.colour)
        assert graph is parked and graph.execute() == {} and graph.reused == CHAIN
        before = graph.read_aov("beauty").pixels
        moved = np.eye(4)
        moved[0, 3] = 0.5
        graph.camera = dataclasses.replace(graph.camera, view=moved @ graph.camera.view)
        assert list(graph.execute()) == CHAIN and graph.reused == []
        after = graph.read_aov("beauty").pixels
        reusing.reuse_graphs = False
        alone = reusing.graph(pipeline, parked.size, parked.colour)
        alone.camera = graph.camera
        alone.execute()
        np.testing.assert_array_equal(after, alone.read_aov("beauty").pixels)
        assert not np.array_equal(before, after)
        reusing.release_graph(alone)
        reusing.release_graph(graph)


def test_adopting_and_releasing_leaks_no_gl_object(tmp_path):
    with RenderSession() as reusing:
        reusing.reuse_graphs = True
        _render(reusing, tmp_path / "first")
        made = track_gl_objects(reusing.ctx)
        counts = []
        for i in range(4):  # the SSR pass and those after it replaced each time
            _render(reusing, tmp_path / f"v{i}", [f"ssr.max_steps={16 if i % 2 else 64}"])
            counts.append(len(alive(made)))
        assert counts[1] == counts[2] == counts[3], counts
    assert alive(made) == []
