"""UsdPrimvarReader_float3 / _float on UsdPreviewSurface inputs, as Storm renders them: the
mesh's primvar of that varname (any interpolation), the reader's fallback where the mesh lacks
it; Storm's fallback surface (displayColor, displayOpacity) for unbound meshes."""

from __future__ import annotations

import re

import numpy as np
import pytest
from helpers.assets import SHARED_ASSETS
from helpers.stages import preview_material, write_stage

from usdrender.output.images import channels_by_name
from usdrender.scene import extract_scene, open_stage, resolve_time
from usdrender.scene.types import PRIMVAR_A, PRIMVAR_RGB

pytestmark = pytest.mark.gl

RGB = ("R", "G", "B")
RGBA = ("R", "G", "B", "A")
# an orthographic camera 4 units across: pixel (row, col) of a 32x32 image sees
# x = (col + 0.5) / 8 - 2, y = 2 - (row + 0.5) / 8
ORTHO = '''
def Camera "Cam" {
    token projection = "orthographic"
    float horizontalAperture = 40
    float verticalAperture = 40
    double3 xformOp:translate = (0, 0, 5)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
'''
PERSPECTIVE = '''
def Camera "Cam" {
    float focalLength = 50
    float horizontalAperture = 24
    float verticalAperture = 24
    float2 clippingRange = (1, 100)
    double3 xformOp:translate = (0, 0, 5)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
'''
DARK = '''
def DistantLight "Off" {
    float inputs:intensity = 0
}
'''
# from above and in front: the highlight sits in the sphere's upper half
SUN = '''
def DistantLight "Sun" {
    float inputs:intensity = 3
    bool inputs:normalize = true
    float3 xformOp:rotateXYZ = (-20, 10, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}
'''


def material(name: str, constants: dict | None = None, readers: dict | None = None) -> str:
    return preview_material(name, readers, **(constants or {}))


def looks(*materials: str) -> str:
    return 'def Scope "Looks" {' + "".join(materials) + "}\n"


def mesh(name: str, points, counts, indices, bound: str | None = None, primvars=(),
         extra: str = "") -> str:
    pts = ", ".join(f"({x:.6f}, {y:.6f}, {z:.6f})" for x, y, z in points)
    api = ' (prepend apiSchemas = ["MaterialBindingAPI"])' if bound else ""
    binding = f"\n    rel material:binding = </Looks/{bound}>" if bound else ""
    lines = "".join(f"\n    {p}" for p in primvars)
    return f'''
def Mesh "{name}"{api} {{
    int[] faceVertexCounts = {list(counts)}
    int[] faceVertexIndices = {list(indices)}
    point3f[] points = [{pts}]
    uniform token subdivisionScheme = "none"{lines}{binding}{extra}
}}
'''


def quad(name: str, x0: float, x1: float, y0: float, y1: float, z: float = 0.0, **kw) -> str:
    return mesh(name, [(x0, y0, z), (x1, y0, z), (x1, y1, z), (x0, y1, z)], [4], [0, 1, 2, 3], **kw)


def two_faces(name: str, **kw) -> str:
    """Two quads side by side, x in [-1.5, 0] (face 0) and [0, 1.5] (face 1), y in [-1, 1]."""
    points = [(-1.5, -1, 0), (0, -1, 0), (1.5, -1, 0), (1.5, 1, 0), (0, 1, 0), (-1.5, 1, 0)]
    return mesh(name, points, [4, 4], [0, 1, 4, 5, 1, 2, 3, 4], **kw)


def sphere_points(radius: float = 0.8, rings: int = 12, segments: int = 24):
    """A latitude-longitude sphere: points, faces (triangles at the poles, quads between)."""
    points = [(0.0, radius, 0.0)]
    for i in range(1, rings):
        theta = np.pi * i / rings
        for j in range(segments):
            phi = 2 * np.pi * j / segments
            points.append((radius * np.sin(theta) * np.sin(phi), radius * np.cos(theta),
                           radius * np.sin(theta) * np.cos(phi)))
    points.append((0.0, -radius, 0.0))
    counts, indices = [], []

    def ring(i, j):
        return 1 + (i - 1) * segments + j % segments

    for j in range(segments):
        counts.append(3)
        indices += [0, ring(1, j), ring(1, j + 1)]
    for i in range(1, rings - 1):
        for j in range(segments):
            counts.append(4)
            indices += [ring(i, j), ring(i + 1, j), ring(i + 1, j + 1), ring(i, j + 1)]
    last = len(points) - 1
    for j in range(segments):
        counts.append(3)
        indices += [last, ring(rings - 1, j + 1), ring(rings - 1, j)]
    return points, counts, indices


def floats(values) -> str:
    return "[" + ", ".join(f"{v:g}" for v in values) + "]"


def colours(values) -> str:
    return "[" + ", ".join(f"({r:g}, {g:g}, {b:g})" for r, g, b in values) + "]"


def _render(render_to, folder, name, body, pipeline="deferred_basic", res="32x32", overrides=()):
    (folder / name).mkdir()
    stage = write_stage(folder / name, body)
    return render_to(stage, pipeline=pipeline, resolution=res, overrides=list(overrides))


def test_roughness_from_a_vertex_primvar_shapes_the_highlight_like_the_constant(render_to, stage_dir):
    points, counts, indices = sphere_points()
    y = np.array(points)[:, 1]
    # the upper hemisphere (equator included) 0.2, the lower 0.8: only faces below the equator
    # interpolate between them
    rough = np.where(y >= -1e-6, 0.2, 0.8)
    pv = f'float[] primvars:rough = {floats(rough)} (interpolation = "vertex")'

    def render(name, **mat):
        body = PERSPECTIVE + SUN + looks(material("M", **mat)) + mesh(
            "Ball", points, counts, indices, bound="M", primvars=[pv])
        out, _ = _render(render_to, stage_dir, name, body, res="48x48")
        return (channels_by_name(out / "lighting.exr", RGB),
                channels_by_name(out / "position.exr", ("P.x", "P.y", "P.z")))

    varying, position = render("varying", readers={"roughness": ("rough", 0.5)})
    smooth, _ = render("smooth", constants={"roughness": 0.2})
    rough_c, _ = render("rough", constants={"roughness": 0.8})
    covered = np.abs(position).sum(-1) > 0
    top = covered & (position[..., 1] > 0.02)
    bottom = covered & (position[..., 1] < -0.8 * np.sin(np.pi / 12) - 0.02)
    assert top.sum() > 200 and bottom.sum() > 200
    # the two constants differ visibly in both halves (the test can fail)
    assert np.abs(smooth - rough_c)[top].max() > 0.05
    assert np.abs(smooth - rough_c)[bottom].max() > 0.005
    tol = 1e-3 * smooth.max()
    assert np.abs(varying - smooth)[top].max() < tol
    assert np.abs(varying - rough_c)[bottom].max() < tol


def test_emission_from_a_primvar_equals_the_constant_with_lights_off(render_to, stage_dir):
    glow = (0.2, 0.5, 1.5)
    body = ORTHO + DARK + looks(
        material("FromPrimvar", readers={"emissiveColor": ("glow", "(0, 0, 0)")}),
        material("Constant", constants={"emissiveColor": f"({glow[0]}, {glow[1]}, {glow[2]})"}))
    prims = (quad("A", -1.5, -0.1, -1.5, 1.5, bound="FromPrimvar",
                  primvars=[f'color3f[] primvars:glow = {colours([glow] * 4)} (interpolation = "vertex")'])
             + quad("B", 0.1, 1.5, -1.5, 1.5, bound="Constant"))
    # an implicit prim takes the primvar's first value
    sphere = '''
def Sphere "S" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    double radius = 0.3
    color3f[] primvars:glow = [(1, 0.25, 0)]
    double3 xformOp:translate = (-0.8, 1.7, 1)
    uniform token[] xformOpOrder = ["xformOp:translate"]
    rel material:binding = </Looks/FromPrimvar>
}
'''
    out, manifest = _render(render_to, stage_dir, "glow", body + prims + sphere)
    assert manifest["stats"]["gbuffer_bytes_per_pixel"] == 40  # emission per pixel
    lit = channels_by_name(out / "lighting.exr", RGB)
    np.testing.assert_allclose(lit[16, 4], glow, rtol=2e-3)  # the primvar, exactly the emission
    np.testing.assert_allclose(lit[16, 27], glow, rtol=2e-3)  # the constant
    np.testing.assert_allclose(lit[2, 9], (1, 0.25, 0), rtol=2e-3, atol=1e-4)  # the sphere
    fwd, _ = _render(render_to, stage_dir, "glow_fwd", body + prims + sphere, pipeline="forward")
    np.testing.assert_allclose(channels_by_name(fwd / "lighting.exr", RGB), lit, atol=2e-3)


def test_the_readers_fallback_where_the_mesh_lacks_the_primvar(render_to, stage_dir):
    body = ORTHO + DARK + looks(
        material("M", constants={"roughness": 0.9, "emissiveColor": "(1, 1, 1)"},
                 readers={"roughness": ("rough", 0.25), "emissiveColor": ("glow", "(0.3, 0.6, 0.9)")}),
        material("Default", readers={"metallic": ("metal", None)}, constants={"metallic": 1}))
    prims = (quad("Lacks", -1.5, -0.1, -1.5, 1.5, bound="M")
             + quad("Has", 0.1, 1.5, -1.5, 1.5, bound="M", primvars=[
                 'float primvars:rough = 0.7',  # one value rather than an array: constant
                 'color3f[] primvars:glow = [(2, 1, 0.5)] (interpolation = "constant")'])
             + quad("NoFallback", -1.5, 1.5, 1.6, 1.9, bound="Default"))
    out, _ = _render(render_to, stage_dir, "fb", body + prims)
    mat = channels_by_name(out / "material.exr", ("roughness", "metallic"))
    lit = channels_by_name(out / "lighting.exr", RGB)
    np.testing.assert_allclose(mat[16, 4, 0], 0.25, atol=1e-3)  # the reader's, not the input's
    np.testing.assert_allclose(lit[16, 4], (0.3, 0.6, 0.9), rtol=2e-3)
    np.testing.assert_allclose(mat[16, 27, 0], 0.7, atol=1e-3)
    np.testing.assert_allclose(lit[16, 27], (2, 1, 0.5), rtol=2e-3)
    np.testing.assert_allclose(mat[1, 16], (0.5, 0.0), atol=1e-3)  # unauthored fallback: 0


@pytest.mark.parametrize("interpolation", ["uniform", "faceVarying"])
def test_float_primvar_per_face(render_to, stage_dir, interpolation):
    values = [0.2, 0.8] if interpolation == "uniform" else [0.2] * 4 + [0.8] * 4
    body = ORTHO + DARK + looks(material("M", readers={"roughness": ("rough", 0.5),
                                                       "diffuseColor": ("tint", None)}))
    tint = [(1, 0, 0), (0, 0, 1)] if interpolation == "uniform" else [(1, 0, 0)] * 4 + [(0, 0, 1)] * 4
    prims = two_faces("Two", bound="M", primvars=[
        f'float[] primvars:rough = {floats(values)} (interpolation = "{interpolation}")',
        f'color3f[] primvars:tint = {colours(tint)} (interpolation = "{interpolation}")'])
    out, _ = _render(render_to, stage_dir, interpolation, body + prims)
    rough = channels_by_name(out / "material.exr", ("roughness",))[..., 0]
    albedo = channels_by_name(out / "albedo.exr", RGB)
    left, right = np.s_[9:23, 5:15], np.s_[9:23, 17:27]
    np.testing.assert_allclose(rough[left], 0.2, atol=1e-3)
    np.testing.assert_allclose(rough[right], 0.8, atol=1e-3)
    np.testing.assert_allclose(albedo[left], np.broadcast_to((1, 0, 0), albedo[left].shape), atol=1e-3)
    np.testing.assert_allclose(albedo[right], np.broadcast_to((0, 0, 1), albedo[right].shape), atol=1e-3)


def _opacity_stage(opacity_values, threshold: float, reader: bool, interpolation="uniform") -> str:
    """A lit grey wall behind two faces (left, right) of a red panel whose opacity is per face
    from displayOpacity (``reader``) or the constant ``opacity_values[0]``."""
    constants = {"diffuseColor": "(0.9, 0.1, 0.1)", "opacityThreshold": threshold}
    if reader:
        panel = material("Panel", constants=constants, readers={"opacity": ("displayOpacity", 1)})
    else:
        panel = material("Panel", constants={**constants, "opacity": opacity_values[0]})
    prims = (quad("Wall", -2, 2, -2, 2, z=-1, bound="Wall")
             + two_faces("P", bound="Panel", primvars=[
                 f'float[] primvars:displayOpacity = {floats(opacity_values)} '
                 f'(interpolation = "{interpolation}")'] if reader else []))
    return PERSPECTIVE + SUN + looks(panel, material("Wall", constants={"diffuseColor": "(0.5, 0.5, 0.5)"})) \
        + prims


def test_opacity_from_display_opacity_cutout_matches_the_constant(render_to, stage_dir):
    # every pixel's own loop: the panel's outline sends the wall around it to the full loop in
    # one render and not in another, and the renders are compared closely
    ov = ["aovs=[lighting]", "output.exr_precision=float", "lighting.occlusion=null",
          "lighting.shading_rate=full"]

    def render(name, *args):
        return _render(render_to, stage_dir, name, _opacity_stage(*args), pipeline="default",
                       overrides=ov)

    cut, manifest = render("cut", [0.3, 0.8], 0.5, True)
    assert manifest["stats"]["transparent_objects"] == 0  # a cutout stays in the G-buffer
    kept, _ = render("kept", [0.8], 0.5, False)
    gone, _ = render("gone", [0.3], 0.5, False)
    a, k, g = (channels_by_name(o / "lighting.exr", RGB) for o in (cut, kept, gone))
    left, right = np.s_[:, :15], np.s_[:, 17:]
    assert np.abs(k - g)[left].max() > 0.05 and np.abs(k - g)[right].max() > 0.05
    np.testing.assert_allclose(a[left], g[left], atol=1e-5)  # 0.3 < 0.5: cut out
    np.testing.assert_allclose(a[right], k[right], atol=1e-5)


def test_opacity_from_a_primvar_is_transparent_like_the_constant(render_to, stage_dir):
    ov = ["aovs=[transparent]", "output.exr_precision=float", "lighting.occlusion=null"]
    a, manifest = _render(render_to, stage_dir, "pv", _opacity_stage([0.4] * 8, 0.0, True, "faceVarying"),
                          pipeline="default", overrides=ov)
    assert manifest["stats"]["transparent_objects"] == 1
    b, _ = _render(render_to, stage_dir, "const", _opacity_stage([0.4], 0.0, False), pipeline="default",
                   overrides=ov)
    c, _ = _render(render_to, stage_dir, "other", _opacity_stage([0.7], 0.0, False), pipeline="default",
                   overrides=ov)
    a, b, c = (channels_by_name(o / "transparent.exr", RGBA) for o in (a, b, c))
    assert np.abs(b - c).max() > 0.05
    # the interpolated 0.4 may round the other way in the half-float HDR target
    np.testing.assert_allclose(a, b, atol=5e-4)


def test_deferred_equals_forward_with_primvar_inputs(render_to, stage_dir):
    points, counts, indices = sphere_points(0.45, 8, 16)
    pts = np.array(points)
    n = len(points)
    ramp = (pts[:, 1] - pts[:, 1].min()) / np.ptp(pts[:, 1])
    shades = np.stack([ramp, 1 - ramp, np.full(n, 0.5)], 1)

    def ball(name, offset, material_name, pvs):
        moved = [(x + offset[0], y + offset[1], z) for x, y, z in points]
        return mesh(name, moved, counts, indices, bound=material_name, primvars=pvs)

    body = PERSPECTIVE + SUN + looks(
        material("Rough", readers={"diffuseColor": ("displayColor", None), "roughness": ("r", None)}),
        material("Metal", constants={"diffuseColor": "(0.8, 0.6, 0.2)"},
                 readers={"emissiveColor": ("glow", None), "metallic": ("m", None)}),
        material("Spec", constants={"useSpecularWorkflow": 1, "roughness": 0.3},
                 readers={"specularColor": ("spec", None), "ior": ("eta", None)}),
        material("Coat", constants={"diffuseColor": "(0.2, 0.3, 0.8)"},
                 readers={"clearcoat": ("cc", None)}),
        material("Occluded", readers={"occlusion": ("ao", None), "diffuseColor": ("displayColor", None)}))
    vertex = '(interpolation = "vertex")'
    body += ball("A", (-0.55, 0.5), "Rough", [f"color3f[] primvars:displayColor = {colours(shades)} {vertex}",
                                              f"float[] primvars:r = {floats(0.1 + 0.8 * ramp)} {vertex}"])
    body += ball("B", (0.55, 0.5), "Metal", [f"color3f[] primvars:glow = {colours(shades * 0.3)} {vertex}",
                                             f"float[] primvars:m = {floats(ramp)} {vertex}"])
    body += ball("C", (-0.55, -0.5), "Spec", [f"color3f[] primvars:spec = {colours(shades)} {vertex}",
                                              f"float[] primvars:eta = {floats(1 + ramp)} {vertex}"])
    body += ball("D", (0.55, -0.5), "Coat", [f"float[] primvars:cc = {floats(ramp)} {vertex}"])
    body += quad("Back", -2, 2, -2, 2, z=-1, bound="Occluded", primvars=[
        'float[] primvars:ao = [0, 1, 1, 0.5] (interpolation = "vertex")',
        'color3f[] primvars:displayColor = [(0.5, 0.5, 0.5)] (interpolation = "constant")'])
    ov = ["lighting.ambient=[0.3, 0.3, 0.3]"]
    deferred, manifest = _render(render_to, stage_dir, "d", body, res="64x64", overrides=ov)
    assert manifest["stats"]["gbuffer_bytes_per_pixel"] == 40
    forward, _ = _render(render_to, stage_dir, "f", body, pipeline="forward", res="64x64",
                         overrides=[o.replace("lighting.", "forward.") for o in ov])
    a = channels_by_name(deferred / "lighting.exr", RGBA)
    b = channels_by_name(forward / "lighting.exr", RGBA)
    assert a.max() > 0.1 and np.abs(a - b).max() < 1e-3 * a.max()
    # the primvars matter: the same stage with the readers' inputs constant renders otherwise
    plain = re.sub(r"(inputs:\w+)\.connect", r"\1_off.connect", body)
    ref, _ = _render(render_to, stage_dir, "plain", plain, res="64x64", overrides=ov)
    assert np.abs(channels_by_name(ref / "lighting.exr", RGBA) - a).max() > 0.05


def test_a_second_float_reader_warns_once_and_gets_its_fallback(render_to, stage_dir):
    # the first reader in UsdPreviewSurface input order (metallic) reaches the vertex data, and
    # clearcoat reads the same primvar and fallback: it shares it; roughness gets its fallback
    body = ORTHO + DARK + looks(material("Two", readers={"roughness": ("r", 0.25),
                                                         "metallic": ("m", 0.5),
                                                         "clearcoat": ("m", 0.5)}))
    body += quad("Q", -1.5, 1.5, -1.5, 1.5, bound="Two", primvars=[
        'float[] primvars:r = [0.9] (interpolation = "constant")',
        'float[] primvars:m = [1] (interpolation = "constant")'])
    out, manifest = render_to(write_stage(stage_dir, body), pipeline="deferred_basic",
                              resolution="32x32", overrides=["aovs=[material]"])
    warned = [w for w in manifest["warnings"] if "/Looks/Two" in w]
    assert len(warned) == 1, manifest["warnings"]
    assert "read by metallic ('m'), clearcoat ('m'); reader fallback used for roughness ('r')" \
        in warned[0]
    mat = channels_by_name(out / "material.exr", ("roughness", "metallic"))
    np.testing.assert_allclose(mat[16, 16], (0.25, 1.0), atol=1e-3)
    scene = _scene(stage_dir / "stage.usda")
    two = next(m for m in scene.materials if m.path == "/Looks/Two")
    assert two.a_inputs == ("metallic", "clearcoat") and two.roughness == 0.25


def test_unbound_mesh_with_display_opacity_is_translucent_like_storm(render_to, stage_dir):
    """Storm's fallback surface shows displayColor and displayOpacity, and a prim with a
    displayOpacity primvar is translucent: equal to a bound material with those constants."""
    ov = ["aovs=[transparent]", "output.exr_precision=float", "lighting.occlusion=null"]
    wall = quad("Wall", -2, 2, -2, 2, z=-1, bound="Wall")
    wall_look = material("Wall", constants={"diffuseColor": "(0.5, 0.5, 0.5)"})
    unbound = quad("Panel", -1, 1, -1, 1, primvars=[
        'color3f[] primvars:displayColor = [(0.9, 0.1, 0.1)] (interpolation = "constant")',
        'float[] primvars:displayOpacity = [0.4] (interpolation = "constant")'])
    bound = quad("Panel", -1, 1, -1, 1, bound="Red")
    red = material("Red", constants={"diffuseColor": "(0.9, 0.1, 0.1)", "opacity": 0.4})
    storm, manifest = _render(render_to, stage_dir, "unbound", PERSPECTIVE + SUN + looks(wall_look) + wall
                              + unbound, pipeline="default", overrides=ov)
    assert manifest["stats"]["transparent_objects"] == 1 and manifest["scene"]["materials"] == 1
    ref, _ = _render(render_to, stage_dir, "bound", PERSPECTIVE + SUN + looks(wall_look, red) + wall
                     + bound, pipeline="default", overrides=ov)
    a = channels_by_name(storm / "transparent.exr", RGBA)
    b = channels_by_name(ref / "transparent.exr", RGBA)
    np.testing.assert_allclose(a, b, atol=1e-5)
    # without displayOpacity the unbound panel stays opaque, in the G-buffer
    opaque = unbound.replace("primvars:displayOpacity", "primvars:other")
    _, manifest = _render(render_to, stage_dir, "opaque", PERSPECTIVE + SUN + looks(wall_look) + wall
                          + opaque, pipeline="default", overrides=ov)
    assert manifest["stats"]["transparent_objects"] == 0


def _scene(path):
    stage = open_stage(str(path))
    return extract_scene(stage, resolve_time(stage, None))


def test_geom_subset_materials_share_the_vertex_primvar(stage_dir):
    """One vertex colour per mesh: a subset material's readers fill the channel the mesh's
    material leaves unread; a subset material reading other primvars gets its fallbacks."""
    subsets = '''
    def GeomSubset "Left" (prepend apiSchemas = ["MaterialBindingAPI"]) {
        uniform token elementType = "face"
        uniform token familyName = "materialBind"
        int[] indices = [0]
        rel material:binding = </Looks/Tinted>
    }
    def GeomSubset "Right" (prepend apiSchemas = ["MaterialBindingAPI"]) {
        uniform token elementType = "face"
        uniform token familyName = "materialBind"
        int[] indices = [1]
        rel material:binding = </Looks/Other>
    }'''
    body = ORTHO + DARK + looks(
        material("Plain", readers={"roughness": ("r", 0.5)}),
        material("Tinted", readers={"diffuseColor": ("tint", "(1, 1, 1)")}),
        material("Other", readers={"emissiveColor": ("glow", None), "roughness": ("r", 0.5)}))
    body += two_faces("Two", bound="Plain", extra=subsets, primvars=[
        'color3f[] primvars:tint = [(0.1, 0.2, 0.3)] (interpolation = "constant")',
        'color3f[] primvars:glow = [(1, 1, 1)] (interpolation = "constant")',
        'float[] primvars:r = [0.7, 0.3] (interpolation = "uniform")'])
    from usdrender import log

    log.take_warnings()
    scene = _scene(write_stage(stage_dir, body))
    (m,) = scene.meshes
    np.testing.assert_allclose(m.colors[:, :3], np.broadcast_to((0.1, 0.2, 0.3), (8, 3)), atol=1e-6)
    by_name = {scene.materials[g.material].path: g for g in m.groups}
    assert by_name["/Looks/Tinted"].primvars == PRIMVAR_RGB | PRIMVAR_A
    assert by_name["/Looks/Other"].primvars == PRIMVAR_A  # glow is not the vertex rgb
    warnings = log.take_warnings()
    assert any("/Looks/Other reads other primvars" in w and "emissiveColor" in w for w in warnings)


def test_info_lists_primvar_readers(stage_dir):
    from usdrender.info import stage_info

    body = ORTHO + DARK + looks(material("M", readers={"diffuseColor": ("tint", None),
                                                       "roughness": ("r", None),
                                                       "metallic": ("m", None)}))
    body += quad("Q", -1, 1, -1, 1, bound="M")
    info = stage_info(str(write_stage(stage_dir, body)))
    assert info["materials"] == ["/Looks/M"]
    assert info["primvar_readers"] == {"/Looks/M": {"diffuseColor": "tint", "metallic": "m"}}
    assert any("reader fallback used for roughness ('r')" in w for w in info["skipped"])


def test_instances_keep_their_prototype_primvars(render_to, stage_dir):
    body = ORTHO + DARK + looks(material("Glow", readers={"emissiveColor": ("glow", None)}))
    proto = quad("Q", -0.4, 0.4, -0.4, 0.4, bound="Glow", primvars=[
        'color3f[] primvars:glow = [(0.5, 1, 0.25)] (interpolation = "constant")'])
    body += '''
def PointInstancer "Field" {
    rel prototypes = [</Field/Q>]
    int[] protoIndices = [0, 0, 0]
    point3f[] positions = [(-1, 0, 0), (0, 0, 0), (1, 0, 0)]
''' + proto.replace("\n", "\n    ") + "\n}\n"
    out, manifest = _render(render_to, stage_dir, "inst", body)
    lit = channels_by_name(out / "lighting.exr", RGB)
    for col in (8, 16, 24):
        np.testing.assert_allclose(lit[16, col], (0.5, 1, 0.25), rtol=2e-3)


@pytest.mark.assets
def test_openusd_connected_scalar_roughness(render_to):
    """testPreviewSurfaceConnectedScalar: six referenced spheres whose roughness comes from a
    scalar ``float primvars:roughness`` (0, 0.2, ..., 1) through a UsdPrimvarReader_float."""
    stage = SHARED_ASSETS / "openusd" / "testUsdImagingGLPreviewSurface" / \
        "testPreviewSurfaceConnectedScalar.usda"
    out, manifest = render_to(stage, pipeline="deferred_basic", resolution="160x120",
                              overrides=["aovs=[material, albedo]"])
    covered = channels_by_name(out / "albedo.exr", ("A",))[..., 0] > 0
    rough = channels_by_name(out / "material.exr", ("roughness",))[..., 0][covered]
    values, counts = np.unique(np.round(rough, 3), return_counts=True)
    np.testing.assert_allclose(values, [0, 0.2, 0.4, 0.6, 0.8, 1.0], atol=2e-3)
    assert counts.min() > 20
