"""Material binding as UsdShade defines it: direct and collection bindings, bindMaterialAs
strength and binding purposes, each checked against the material USD's own API reports for the
same prim, plus --material-purpose on the command line and the rules `usdrender info` shows."""

import pytest
from helpers.stages import preview_material, write_stage
from pxr import UsdShade
from typer.testing import CliRunner

from usdrender.cli import app
from usdrender.errors import InputError
from usdrender.info import stage_info
from usdrender.scene import extract_scene, open_stage, resolve_time

pytestmark = pytest.mark.gl

LOOKS = 'def Scope "Looks" {' + "".join(
    preview_material(name, diffuseColor=colour) for name, colour in (
        ("Red", "(0.8, 0.1, 0.1)"), ("Green", "(0.1, 0.8, 0.1)"), ("Blue", "(0.1, 0.1, 0.8)"),
        ("Grey", "(0.4, 0.4, 0.4)"), ("Gold", "(0.9, 0.7, 0.2)"))) + "}\n"


def _quad(name: str, x: float, extra: str = "") -> str:
    return f'''
    def Mesh "{name}" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [({x}, 0, 0), ({x + 1}, 0, 0), ({x + 1}, 1, 0), ({x}, 1, 0)]
        {extra}
    }}'''


# /World binds Red to the collection "hero" (Direct and Weak) with strongerThanDescendants, so
# it wins over Direct's own binding but not over Weak's (weakerThanDescendants is the default,
# and "hero" does not include Weak's child). Purposes: Preview has a preview binding and a full
# one, Full only a full one (so preview falls back to its all-purpose binding), and the preview
# collection "previewed" binds Gold to Collected.
STAGE = '''
def Xform "World" (
    prepend apiSchemas = ["MaterialBindingAPI", "CollectionAPI:hero", "CollectionAPI:previewed"]
) {
    rel collection:hero:includes = [</World/Direct>, </World/Weak>]
    rel collection:previewed:includes = </World/Collected>
    rel material:binding:collection:hero = [</World.collection:hero>, </Looks/Red>] (
        bindMaterialAs = "strongerThanDescendants"
    )
    rel material:binding:collection:preview:previewed = [</World.collection:previewed>, </Looks/Gold>]
''' + _quad("Direct", 0, "rel material:binding = </Looks/Blue>") + '''
    def Xform "Weak" (prepend apiSchemas = ["MaterialBindingAPI"]) {
        rel material:binding = </Looks/Grey>
''' + _quad("Child", 2) + '''
    }
''' + _quad("Preview", 4, "rel material:binding:preview = </Looks/Green>\n"
            "        rel material:binding:full = </Looks/Blue>\n"
            "        rel material:binding = </Looks/Grey>") \
    + _quad("Full", 6, "rel material:binding:full = </Looks/Blue>\n"
            "        rel material:binding = </Looks/Green>") \
    + _quad("Collected", 8, "rel material:binding = </Looks/Grey>") + '''
}
''' + LOOKS

PRIMS = ("/World/Direct", "/World/Weak/Child", "/World/Preview", "/World/Full", "/World/Collected")


def _bound(stage_dir, purpose):
    path = write_stage(stage_dir, STAGE)
    stage = open_stage(str(path))
    scene = extract_scene(stage, resolve_time(stage, None), material_purpose=purpose)
    ours = {m.path: scene.materials[m.groups[0].material].path for m in scene.meshes}
    token = {"preview": UsdShade.Tokens.preview, "full": UsdShade.Tokens.full,
             "all": UsdShade.Tokens.allPurpose}[purpose]
    usd = {p: str(UsdShade.MaterialBindingAPI(stage.GetPrimAtPath(p)).ComputeBoundMaterial(token)[0]
                  .GetPath()) for p in PRIMS}
    return ours, usd, scene


@pytest.mark.parametrize("purpose", ["preview", "full", "all"])
def test_every_prim_gets_the_material_usd_computes(stage_dir, purpose):
    ours, usd, _ = _bound(stage_dir, purpose)
    assert ours == usd


def test_collection_strength_and_purpose_rules(stage_dir):
    """What each rule decides, spelled out (the parametrized test holds USD to them too)."""
    preview, _, _ = _bound(stage_dir, "preview")
    full, _, _ = _bound(stage_dir, "full")
    # strongerThanDescendants on the collection beats the prim's own direct binding
    assert preview["/World/Direct"] == "/Looks/Red"
    # a collection includes its members' descendants: Weak's child is in "hero" through Weak, and
    # the stronger collection binding on /World beats Weak's direct one
    assert preview["/World/Weak/Child"] == "/Looks/Red"
    # purposes: preview takes the preview binding, full the full one
    assert preview["/World/Preview"] == "/Looks/Green" and full["/World/Preview"] == "/Looks/Blue"
    # no preview binding: falls back to the all-purpose one
    assert preview["/World/Full"] == "/Looks/Green" and full["/World/Full"] == "/Looks/Blue"
    # a binding for the asked purpose wins over every all-purpose one, even a direct binding on
    # the prim itself; it applies to that purpose only
    assert preview["/World/Collected"] == "/Looks/Gold" and full["/World/Collected"] == "/Looks/Grey"


def test_info_shows_which_rule_bound_each_material(stage_dir):
    info = stage_info(str(write_stage(stage_dir, STAGE)), material_purpose="preview")
    red = info["bindings"]["/Looks/Red"]
    assert red == {"collection /World.collection:hero (all purpose, strongerThanDescendants)": 2}
    green = info["bindings"]["/Looks/Green"]
    assert set(green) == {"direct on /World/Preview (preview purpose, weakerThanDescendants)",
                          "direct on /World/Full (all purpose, weakerThanDescendants)"}
    assert info["material_purpose"] == "preview"


def test_material_purpose_option(stage_dir, tmp_path):
    stage = write_stage(stage_dir, STAGE)
    result = CliRunner().invoke(app, ["render", str(stage), "-o", str(tmp_path / "o"), "--res", "8x8",
                                      "--material-purpose", "final"])
    assert result.exit_code == 2
    assert "--material-purpose final: expected one of preview, full, all" in result.output
    result = CliRunner().invoke(app, ["info", str(stage), "--json", "--material-purpose", "full"])
    assert result.exit_code == 0, result.output
    assert '"material_purpose": "full"' in result.output
    with pytest.raises(InputError):
        extract_scene(open_stage(str(stage)), resolve_time(open_stage(str(stage)), None),
                      material_purpose="final")


def test_binding_on_instance_root_resolves_per_purpose(stage_dir):
    """Instances are grouped by the material their root gets for the asked purpose."""
    body = '''
def Xform "Proto" (kind = "component") {''' + _quad("Leaf", 0) + '''
}
def Xform "A" (
    instanceable = true
    prepend references = </Proto>
    prepend apiSchemas = ["MaterialBindingAPI"]
) {
    rel material:binding:preview = </Looks/Red>
    rel material:binding = </Looks/Blue>
}
def Xform "B" (
    instanceable = true
    prepend references = </Proto>
    prepend apiSchemas = ["MaterialBindingAPI"]
) {
    rel material:binding = </Looks/Blue>
}
''' + LOOKS
    path = write_stage(stage_dir, body)
    for purpose, want in (("preview", {"/Looks/Red": 1, "/Looks/Blue": 1}),
                          ("full", {"/Looks/Blue": 2})):
        stage = open_stage(str(path))
        scene = extract_scene(stage, resolve_time(stage, None), material_purpose=purpose)
        got: dict[str, int] = {}
        for mesh in scene.meshes:
            name = scene.materials[mesh.groups[0].material].path
            got[name] = got.get(name, 0) + mesh.instances.shape[0]
        # /Proto itself is drawn too (unbound, displayColor): leave it out
        got.pop("<displayColor>", None)
        assert got == want
