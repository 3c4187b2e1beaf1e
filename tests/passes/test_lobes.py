"""Lobe and light-group AOVs: they add up to lighting on every built-in pipeline and in every
lighting mode, diffuse is Lambert's closed form under one light, each light group alone is a
render with only its light, and a render that asks for none of them has no extra outputs."""

from pathlib import Path

import numpy as np
import pytest
from helpers.stages import DEFAULT_SCENE, ortho_camera, preview_material, write_stage

from usdrender.pipeline import load_pipeline
from usdrender.scene.light_groups import LightGroups, group_name, light_groups

pytestmark = pytest.mark.gl

PIPELINES = sorted(p.stem for p in (Path(__file__).resolve().parents[2] / "pipelines").glob("*.yaml"))
LOBES = ("diffuse", "specular", "emission")
ALBEDO = np.array([0.6, 0.4, 0.2])


@pytest.fixture(scope="module")
def frames():
    from usdrender.session import RenderSession
    from usdrender.timed_frames import TimedFrames

    with RenderSession() as session:
        yield TimedFrames(session)


def _load(frames, stage: Path) -> None:
    """Load ``stage`` on the module's session unless it is the one loaded."""
    if getattr(frames, "loaded", None) != stage:
        frames.load(str(stage))
        frames.loaded = stage


def _shading_instance(pipeline) -> str:
    return next(p.name for p in pipeline.passes if p.type_name in ("lighting", "forward"))


def _render(frames, name: str, sets: list[str], aovs: list[str]) -> dict[str, np.ndarray]:
    pipeline = load_pipeline(name, sets)
    graph = frames.graph(pipeline, aovs=[*aovs, "beauty", "display"])
    try:
        graph.execute()
        return {a: graph.read_aov(a).pixels[..., :3].astype(np.float64) for a in aovs}
    finally:
        frames.release(graph)


def _assert_sums(images: dict[str, np.ndarray], parts: list[str]) -> None:
    lighting = images["lighting"]
    total = sum(images[p] for p in parts)
    # 1e-5 of each pixel's value, with a floor of 1e-7 of the peak for the dark ones
    bound = 1e-5 * np.maximum(np.abs(lighting), 1e-2 * lighting.max())
    assert (np.abs(total - lighting) <= bound).all(), np.abs(total - lighting).max()


@pytest.mark.parametrize("name,mode", [*((p, None) for p in PIPELINES),
                                       *(("default", m) for m in ("fullscreen", "volumes", "clustered"))])
def test_lobes_and_light_groups_sum_to_lighting(frames, name, mode):
    """On the default scene (four lights, a textured dome, an emissive lamp): the default
    pipeline with a group per light (six groups: two draws of four), the others with the
    attribute's groups (default and dome), at 20 x 12."""
    _load(frames, DEFAULT_SCENE)
    pipeline = load_pipeline(name)
    instance = _shading_instance(pipeline)
    per_light = name == "default" and mode is None
    sets = ["resolution=[20,12]", f"{instance}.light_groups={'per_light' if per_light else 'attribute'}"]
    sets += [f"{instance}.mode={mode}"] if mode else []
    scene = frames.scene
    groups = light_groups(tuple(scene.lights.paths), tuple(scene.lights.groups), "", per_light)
    assert len(groups.names) == (6 if per_light else 2)
    # the lighting pass's indirect light is its own AOV, not part of diffuse
    spec = next(p for p in pipeline.passes if p.name == instance)
    parts = [*LOBES, *(["indirect"] if instance == "lighting" and spec.params.indirect.enable else [])]
    images = _render(frames, name, sets, ["lighting", *parts, *groups.aovs])
    assert images["lighting"].max() > 1.0
    _assert_sums(images, parts)
    if "indirect" in parts:
        assert images["indirect"].max() > 0
    _assert_sums(images, list(groups.aovs))
    assert images["emission"].max() > 0 and images["specular"].max() > 0
    assert all(images[a].max() > 0 for a in groups.aovs if a != "lightgroup_default")


def _two_lights(folder: Path, lights: str, glass: bool = False) -> Path:
    """A quad filling an orthographic view from +Z, a specular-0 material (ior 1: F0 = 0, and
    the lights arrive along the view, so F = F0), and ``lights``; with ``glass`` a transparent
    quad over its left half."""
    looks = 'def Scope "Looks" {' + preview_material(
        "M", diffuseColor=f"({', '.join(map(str, ALBEDO))})", ior=1.0, roughness=0.5) + preview_material(
        "Glass", diffuseColor="(0.2, 0.5, 0.9)", opacity=0.4, roughness=0.2) + "}\n"
    cover = '''
def Mesh "Glass" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-2, -2, 1), (0, -2, 1), (0, 2, 1), (-2, 2, 1)]
    rel material:binding = </Looks/Glass>
}
''' if glass else ""
    quad = '''
def Mesh "Quad" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0)]
    rel material:binding = </Looks/M>
}
'''
    return write_stage(folder, ortho_camera(3.0) + looks + quad + cover + lights)


KEY = '''
def DistantLight "Key" {
    float inputs:intensity = 2.5
    float inputs:angle = 0
    string usdrender:lightGroup = "key"
    string karma:light:lpetag = "ignored"
}
'''
FILL = '''
def DistantLight "Fill" {
    float inputs:intensity = 1.5
    float inputs:angle = 0
    color3f inputs:color = (0.5, 0.7, 1)
    string karma:light:lpetag = "fill"
    float3 xformOp:rotateXYZ = (40, 25, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}
'''


def test_diffuse_is_lambert_and_specular_zero(frames, tmp_path):
    """One distant light of irradiance E along the view onto a specular-0 surface: diffuse is
    albedo / pi * E at every pixel, specular 0, and lighting their sum."""
    _load(frames, _two_lights(tmp_path, KEY))
    images = _render(frames, "deferred_basic", ["resolution=[16,16]"], ["lighting", *LOBES])
    np.testing.assert_allclose(images["diffuse"], np.broadcast_to(ALBEDO / np.pi * 2.5, (16, 16, 3)),
                               rtol=1e-5)
    assert np.abs(images["specular"]).max() < 1e-6 * images["diffuse"].max()
    assert not images["emission"].any()
    _assert_sums(images, list(LOBES))


def test_each_light_group_is_its_light_alone(frames, tmp_path):
    """Two lights in two groups (usdrender:lightGroup winning over karma:light:lpetag; Karma's
    tag alone): each group equals a render of the stage with only its light (whose lighting is
    float32 too, as it asks for two groups: the same program). Transmission is what the
    transparent pass adds to lighting."""
    sets, name = ["resolution=[16,16]"], "forward"
    _load(frames, _two_lights(tmp_path, KEY + FILL, glass=True))
    both = _render(frames, name, sets, ["lighting", "lightgroup_key", "lightgroup_fill",
                                        "transparent", "transmission"])
    _assert_sums(both, ["lightgroup_key", "lightgroup_fill"])
    # the glass over the left half: the transparent pass adds transmission to the image under
    # it (the lighting, in this pipeline) there, and nothing elsewhere
    added = np.abs(both["transmission"]).max(axis=-1)
    assert (added[:, :6] > 0.01).all() and not added[:, 10:].any()
    np.testing.assert_allclose(both["lighting"] + both["transmission"], both["transparent"], rtol=1e-6)
    for group, light in (("key", KEY), ("fill", FILL)):
        folder = tmp_path / group
        folder.mkdir()
        _load(frames, _two_lights(folder, light, glass=True))
        alone = _render(frames, name, sets, ["lighting", f"lightgroup_{group}", "lightgroup_default"])
        assert alone["lighting"].max() > 0.05 and not alone["lightgroup_default"].any()
        np.testing.assert_allclose(both[f"lightgroup_{group}"], alone["lighting"], rtol=1e-6,
                                   atol=1e-7 * alone["lighting"].max())


def test_not_requested_adds_nothing(frames):
    """Without a lobe or group AOV the shading passes keep their half-float output, declare no
    extra target and compile no split variant."""
    _load(frames, DEFAULT_SCENE)
    for name in ("default", "forward"):
        pipeline = load_pipeline(name, ["resolution=[8,8]"])
        instance = _shading_instance(pipeline)
        for aovs, splits in ((["lighting"], False), (["lighting", "diffuse"], True)):
            graph = frames.graph(pipeline, aovs=[*aovs, "beauty"])
            try:
                node = next(n for n in graph.nodes if n.name == instance)
                out = node.reflection.output("out").format
                assert out.dtype == ("f4" if splits else "f2")
                assert ("diffuse" in node.reflection.internal) == splits
                assert (node.instance.splits is not None) == splits
            finally:
                frames.release(graph)


def test_group_names():
    assert group_name(" key light/2 ") == "key_light_2"
    groups = light_groups(("/L/Sun", "/L/Lamp", "<headlight>"), ("key", "", "headlight"), None, False)
    assert isinstance(groups, LightGroups)
    assert groups.names == ("default", "key", "headlight")
    assert list(groups.light_index) == [1, 0, 2] and groups.dome_index == groups.default_index == 0
    per_light = light_groups(("/L/Sun", "/L/Lamp"), ("key", ""), "sky", True)
    assert per_light.aovs == ("lightgroup_default", "lightgroup_L_Sun", "lightgroup_L_Lamp",
                              "lightgroup_sky")


def test_unknown_or_family_group_is_bad_input(render_to, tmp_path):
    from usdrender.errors import InputError

    with pytest.raises(InputError, match=r"lightgroup_\*' stands for AOVs named per scene"):
        load_pipeline("default", ["aovs=[lightgroup_*]"])
    stage = _two_lights(tmp_path, KEY)
    with pytest.raises(InputError, match=r"the stage has no light group 'nope' \(its groups: default, key\)"):
        render_to(stage, pipeline="deferred_basic", overrides=["aovs=[lightgroup_nope]", "resolution=[8,8]"])


PRODUCT = '''
def Scope "Render" {
    def RenderSettings "Main" {
        int2 resolution = (16, 16)
        rel products = </Render/Groups>
    }
    def RenderProduct "Groups" {
        token productName = "groups.exr"
        rel orderedVars = [</Render/Vars/key>]
    }
    def Scope "Vars" {
        def RenderVar "key" {
            string sourceName = "lightgroup_key"
            token dataType = "color3f"
        }
    }
}
'''


def test_a_render_var_names_a_light_group(render_to, tmp_path):
    """A RenderProduct's var asks for a light group by its AOV name, as an `aovs` entry does:
    its channels are the group's light, and a group the stage lacks is bad input."""
    from usdrender.errors import InputError
    from usdrender.output.images import channels_by_name

    stage = _two_lights(tmp_path, KEY + FILL)
    stage.write_text(stage.read_text() + PRODUCT)
    product, _ = render_to(stage, pipeline="deferred_basic", settings="/Render/Main")
    asked, _ = render_to(stage, pipeline="deferred_basic", resolution="16x16",
                         overrides=["aovs=[lightgroup_key]", "output.exr_precision=float"])
    rgb = ("R", "G", "B")
    key = channels_by_name(product / "groups.exr", rgb)
    assert key.max() > 0.05
    np.testing.assert_array_equal(key, channels_by_name(asked / "lightgroup_key.exr", rgb))
    stage.write_text(stage.read_text().replace('"lightgroup_key"', '"lightgroup_nope"'))
    with pytest.raises(InputError, match="the stage has no light group 'nope'"):
        render_to(stage, pipeline="deferred_basic", settings="/Render/Main")
