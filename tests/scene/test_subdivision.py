"""Subdivision surfaces (scene/subdivision.py): refinement against the schemes' analytic limit
points, the subdivision tags, primvars refined with the mesh, and --complexity end to end."""

import json

import numpy as np
import pytest
from helpers.cli import invoke
from helpers.stages import write_stage
from pxr import Gf, Usd, UsdGeom

from usdrender.errors import InputError
from usdrender.output.images import channels_by_name
from usdrender.scene import subdivision as sd
from usdrender.scene.meshes import extract_mesh

CUBE_POINTS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
CUBE_FACES = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
TETRA_POINTS = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float)
TETRA_FACES = [[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]]


def _grid(n: int = 3):
    """An open n x n grid of unit quads in z = 0."""
    points = np.array([[x, y, 0] for y in range(n + 1) for x in range(n + 1)], float)
    faces = [[y * (n + 1) + x, y * (n + 1) + x + 1, (y + 1) * (n + 1) + x + 1, (y + 1) * (n + 1) + x]
             for y in range(n) for x in range(n)]
    return points, faces


def _refine(points, faces, levels, scheme="catmullClark", **tags):
    counts = np.array([len(f) for f in faces])
    mesh = sd.prepare(counts, np.concatenate(faces), points, sd.SubdivTags(scheme=scheme, **tags))
    return sd.refine(mesh, scheme, levels)


def test_catmull_clark_first_step_and_limit_of_a_cube_corner():
    # first step: (F + 2R + (n - 3) P) / n with F = (1,1,1)/3, R = (2/3)(1,1,1), n = 3
    np.testing.assert_allclose(_refine(CUBE_POINTS, CUBE_FACES, 1).vertex[7], [5 / 9] * 3)
    # limit point (n^2 P + 4 sum(neighbours) + sum(diagonals)) / (n (n + 5)) = 12/24
    np.testing.assert_allclose(_refine(CUBE_POINTS, CUBE_FACES, 6).vertex[7], [0.5] * 3, atol=1e-4)


def test_catmull_clark_makes_n_quads_of_every_n_gon_and_keeps_the_surface_closed():
    refined = _refine(CUBE_POINTS, CUBE_FACES, 2)
    assert refined.counts.tolist() == [4] * 6 * 16
    assert refined.parent_face.tolist() == np.repeat(np.arange(6), 16).tolist()
    edges = sd._edges(refined.counts, refined.indices, refined.n_points)
    assert (edges.faces == 2).all()  # every edge shared by two faces: no cracks
    # a pentagon and a triangle: five and three quads
    pent = _refine(np.array([[np.cos(a), np.sin(a), 0] for a in np.linspace(0, 2 * np.pi, 6)[:5]]
                            + [[0, 0, -2]]), [[0, 1, 2, 3, 4], [0, 5, 1]], 1)
    assert pent.counts.size == 8 and pent.parent_face.tolist() == [0] * 5 + [1] * 3


def test_loop_limit_of_a_tetrahedron_corner():
    # Loop's limit: (1 - n chi) P + chi sum(neighbours), chi = 1 / (3 / (8 beta) + n), n = 3
    beta = (5 / 8 - (3 / 8 + np.cos(2 * np.pi / 3) / 4) ** 2) / 3
    chi = 1 / (3 / (8 * beta) + 3)
    limit = (1 - 3 * chi) * TETRA_POINTS[0] + chi * TETRA_POINTS[1:].sum(axis=0)
    refined = _refine(TETRA_POINTS, TETRA_FACES, 6, scheme="loop")
    np.testing.assert_allclose(refined.vertex[0], limit, atol=1e-4)
    assert refined.counts.size == 4 * 4 ** 6 and (refined.counts == 3).all()


def test_infinitely_sharp_creases_keep_the_cube():
    loops = [f + [f[0]] for f in CUBE_FACES]  # every edge of the cube, sharpness 10
    refined = _refine(CUBE_POINTS, CUBE_FACES, 3, crease_indices=np.concatenate(loops),
                      crease_lengths=np.full(6, 5), crease_sharpness=np.full(6, 10.0))
    np.testing.assert_allclose(np.abs(refined.vertex).max(axis=1), 1.0, atol=1e-12)


def test_crease_sharpness_moves_a_corner_from_smooth_to_sharp():
    """One crease loop around the top face: a fractional sharpness lies between the smooth and
    the sharp surface, and a sharpness of 2 holds for two levels, then relaxes."""
    top = CUBE_FACES[1]  # the x = 1 face, its four edges creased
    corner = top[0]

    def corner_at(sharpness, levels=4):
        tags = {} if sharpness == 0 else dict(crease_indices=np.array(top + [top[0]]),
                                              crease_lengths=np.array([5]),
                                              crease_sharpness=np.array([sharpness]))
        return np.linalg.norm(_refine(CUBE_POINTS, CUBE_FACES, levels, **tags).vertex[corner])

    smooth, half, one, two, sharp = (corner_at(s) for s in (0, 0.5, 1, 2, 100))
    assert smooth < half < one < two < sharp


def test_boundary_rules():
    points, faces = _grid(2)
    pinned = _refine(points, faces, 2)  # edgeAndCorner: boundary corners stay
    np.testing.assert_allclose(pinned.vertex[[0, 2, 6, 8]], points[[0, 2, 6, 8]])
    smoothed = _refine(points, faces, 2, boundary="edgeOnly")
    assert np.linalg.norm(smoothed.vertex[0] - points[0]) > 0.1
    # boundary edges are the crease rule: their points stay on the boundary lines
    np.testing.assert_allclose(pinned.vertex[1], points[1])
    assert np.allclose(pinned.vertex[:, 2], 0.0)  # a flat grid stays flat
    # none: faces that touch the boundary are not drawn (here all four faces of the 2 x 2 grid)
    points, faces = _grid(3)
    hidden = sd.drawn(_refine(points, faces, 1, boundary="none"))
    assert set(hidden.parent_face.tolist()) == {4}  # only the middle face of the 3 x 3 grid


def test_holes_are_refined_but_not_drawn():
    points, faces = _grid(3)
    full = _refine(points, faces, 2)
    holed = _refine(points, faces, 2, holes=np.array([4]))
    np.testing.assert_allclose(holed.vertex, full.vertex)  # the hole still shapes the surface
    drawn = sd.drawn(holed)
    assert 4 not in drawn.parent_face and drawn.counts.size == 8 * 16


def test_face_varying_values_are_refined_bilinearly():
    points, faces = _grid(2)
    counts = np.full(4, 4)
    indices = np.concatenate(faces)
    uv = points[indices][:, :2] / 2.0  # per corner: uv = xy / 2
    mesh = sd.prepare(counts, indices, points, sd.SubdivTags(), face_varying=uv)
    refined = sd.refine(mesh, "catmullClark", 2)
    assert refined.face_varying.shape == (refined.indices.size, 2)
    # bilinear within each face: every refined corner's uv is its bilinear position / 2 on the
    # control face; the interior point (1, 1) and the edge midpoints of a flat regular grid
    # are where Catmull-Clark puts them, so there uv = xy / 2 exactly
    centre = np.flatnonzero(refined.indices == 4)
    np.testing.assert_allclose(refined.face_varying[centre], 0.5)
    np.testing.assert_allclose(refined.vertex[4], [1, 1, 0])


def _usd_mesh(points, faces, **attrs):
    stage = Usd.Stage.CreateInMemory()
    mesh = UsdGeom.Mesh.Define(stage, "/M")
    mesh.CreateFaceVertexCountsAttr([len(f) for f in faces])
    mesh.CreateFaceVertexIndicesAttr([int(i) for f in faces for i in f])
    mesh.CreatePointsAttr([Gf.Vec3f(*map(float, p)) for p in points])
    for name, value in attrs.items():
        mesh.GetPrim().GetAttribute(name).Set(value)
    return stage, mesh


def test_extraction_refines_by_the_authored_scheme_and_maps_faces_to_the_cage():
    stage, mesh = _usd_mesh(CUBE_POINTS, CUBE_FACES)  # scheme unauthored: catmullClark
    cage = extract_mesh(mesh, Usd.TimeCode.Default(), True)
    refined = extract_mesh(mesh, Usd.TimeCode.Default(), True, refine_level=2)
    assert cage.subdivided and not refined.subdivided
    assert cage.indices.shape[0] == 12 and refined.indices.shape[0] == 6 * 16 * 2
    # each triangle keeps the control face it came from (GeomSubsets name those)
    assert np.bincount(refined.tri_face).tolist() == [32] * 6
    np.testing.assert_allclose(np.linalg.norm(refined.normals, axis=1), 1.0, atol=1e-5)
    for scheme, triangles in (("none", 12), ("bilinear", 12)):
        mesh.CreateSubdivisionSchemeAttr(scheme)
        arrays = extract_mesh(mesh, Usd.TimeCode.Default(), True, refine_level=2)
        # neither is a cage of a smoother surface (no "control cage" warning for them)
        assert arrays.indices.shape[0] == triangles and not arrays.subdivided


def test_loop_on_quads_warns_and_draws_the_cage():
    from usdrender import log

    stage, mesh = _usd_mesh(CUBE_POINTS, CUBE_FACES, subdivisionScheme="loop")
    log.begin_render()
    arrays = extract_mesh(mesh, Usd.TimeCode.Default(), True, refine_level=1)
    assert arrays.indices.shape[0] == 12
    assert any("loop subdivision needs triangles" in w for w in log.given_warnings())


def test_hole_faces_of_an_unrefined_mesh_are_not_drawn():
    points, faces = _grid(2)
    stage, mesh = _usd_mesh(points, faces, subdivisionScheme="none")
    mesh.CreateHoleIndicesAttr([1, 2])
    arrays = extract_mesh(mesh, Usd.TimeCode.Default(), True)
    assert sorted(set(arrays.tri_face.tolist())) == [0, 3]


def _hull_area(xy: np.ndarray) -> float:
    """Area of the convex hull of 2-D points (Andrew's monotone chain)."""
    pts = sorted(map(tuple, np.round(xy, 12)))

    def turn(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def half(seq):
        out: list = []
        for p in seq:
            while len(out) >= 2 and turn(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out

    hull = np.array(half(pts)[:-1] + half(pts[::-1])[:-1])
    x, y = hull[:, 0], hull[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1)))


CUBE_STAGE = '''
def Camera "Cam" {{
    token projection = "orthographic"
    float horizontalAperture = 30
    float verticalAperture = 30
    double3 xformOp:translate = (0, 0, 5)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
def DistantLight "Sun" {{
    float inputs:intensity = 1
    bool inputs:normalize = true
}}
def Scope "Looks" {{
    def Material "Red" {{
        token outputs:surface.connect = </Looks/Red/Surface.outputs:surface>
        def Shader "Surface" {{
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor = (1, 0, 0)
            token outputs:surface
        }}
    }}
}}
def Mesh "Cube" {{
    int[] faceVertexCounts = [4, 4, 4, 4, 4, 4]
    int[] faceVertexIndices = {indices}
    point3f[] points = {points}
    color3f[] primvars:displayColor = [(0.5, 0.5, 0.5)]
    def GeomSubset "Front" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
        uniform token elementType = "face"
        uniform token familyName = "materialBind"
        int[] indices = [5]
        rel material:binding = </Looks/Red>
    }}
}}
'''


def _cube_stage(folder, points: np.ndarray):
    """CUBE_STAGE with the cube's points."""
    return write_stage(folder, CUBE_STAGE.format(
        indices=str(np.concatenate(CUBE_FACES).tolist()),
        points="[" + ", ".join(f"({x}, {y}, {z})" for x, y, z in points) + "]"))


@pytest.mark.gl
def test_complexity_refines_the_drawn_silhouette_and_keeps_subset_materials(render_to, stage_dir):
    """An orthographic view down -z of a cube of side 1 (view 3 x 3 units): the cage covers 1/9
    of the frame; refined, the silhouette is the projection of the refined surface, and the
    front face's subset material stays on the front face's children."""
    points = CUBE_POINTS * 0.5
    stage = _cube_stage(stage_dir, points)
    res = 96
    coverage = {}
    for complexity in ("low", "veryhigh"):
        out, manifest = render_to(stage, resolution=f"{res}x{res}", complexity=complexity,
                                  pipeline="forward")
        alpha = channels_by_name(out / "beauty.exr", ("A",))[..., 0]
        coverage[complexity] = float(alpha.mean())
        rgb = channels_by_name(out / "beauty.exr", ("R", "G", "B"))
        centre = rgb[res // 2, res // 2]
        assert centre[0] > 0.05 and centre[0] > 5 * max(centre[1], centre[2])  # the red front
        if complexity == "veryhigh":  # just inside the silhouette's left edge: a side face, grey
            rim = rgb[res // 2, int(np.flatnonzero(alpha[res // 2] > 0.99)[0]) + 1]
            assert rim[0] > 0 and rim[0] == pytest.approx(rim[1], rel=0.05)
        assert manifest["scene"]["complexity"] == complexity
    assert coverage["low"] == pytest.approx(1 / 9, rel=0.03)
    limit = _refine(points, CUBE_FACES, 5).vertex
    assert coverage["veryhigh"] == pytest.approx(_hull_area(limit[:, :2]) / 9, rel=0.03)
    assert coverage["veryhigh"] < 0.8 * coverage["low"]


def test_unknown_complexity_is_refused_before_rendering(tmp_path):
    from usdrender.prepare import prepare
    from usdrender.render import RenderRequest

    stage = write_stage(tmp_path, 'def Sphere "S" {}')
    with pytest.raises(InputError, match="--complexity extreme"):
        prepare(RenderRequest(stage=str(stage), outdir=str(tmp_path / "out"), complexity="extreme"))


@pytest.mark.gl
def test_a_sweep_varies_complexity_like_separate_renders(render_to, stage_dir):
    stage = _cube_stage(stage_dir, CUBE_POINTS * 0.5)
    out = stage_dir / "sweep"
    ran = invoke("sweep", stage, "-o", out, "--res", "48x48", "-p", "forward", "--score", "none",
                 "--vary", "complexity=low,high")
    assert ran.returncode == 0, ran.stderr
    variants = json.loads((out / "sweep.json").read_text())["variants"]
    for variant, complexity in zip(variants, ("low", "high"), strict=True):
        alone, _ = render_to(stage, resolution="48x48", pipeline="forward", complexity=complexity)
        swept = channels_by_name(out / variant["folder"] / "beauty.exr", ("R", "G", "B", "A"))
        np.testing.assert_array_equal(swept, channels_by_name(alone / "beauty.exr", ("R", "G", "B", "A")))
    low, high = (channels_by_name(out / v["folder"] / "beauty.exr", ("A",)).mean() for v in variants)
    assert high < 0.8 * low


def test_info_counts_the_refined_triangles_and_refuses_an_unknown_complexity(stage_dir):
    stage = _cube_stage(stage_dir, CUBE_POINTS * 0.5)
    counts = {}
    for complexity in ("low", "medium", "veryhigh"):
        ran = invoke("info", stage, "--json", "--complexity", complexity)
        assert ran.returncode == 0, ran.stderr
        info = json.loads(ran.stdout)
        assert info["complexity"] == complexity
        counts[complexity] = info["triangles"]
    assert counts == {"low": 12, "medium": 12 * 4, "veryhigh": 12 * 64}
    ran = invoke("info", stage, "--complexity", "max")
    assert ran.returncode == 2 and "--complexity max: expected one of low" in ran.stderr
