"""Mesh extraction without GL: triangulation, orientation, primvar interpolation, normals."""

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from usdrender.scene.meshes import extract_mesh, smooth_point_normals, triangulate
from usdrender.scene.types import PrimvarSource


def _mesh(counts, indices, points, **attrs):
    stage = Usd.Stage.CreateInMemory()
    mesh = UsdGeom.Mesh.Define(stage, "/M")
    mesh.CreateFaceVertexCountsAttr(counts)
    mesh.CreateFaceVertexIndicesAttr(indices)
    mesh.CreatePointsAttr([Gf.Vec3f(*p) for p in points])
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    for key, value in attrs.items():
        if key == "orientation":
            mesh.CreateOrientationAttr(value)
    return stage, mesh


def _tri_normals(positions, tris):
    p0, p1, p2 = (positions[tris[:, i]] for i in range(3))
    n = np.cross(p1 - p0, p2 - p0)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def test_fan_triangulation_of_mixed_faces():
    topo = triangulate(np.array([3, 4, 5]), np.arange(12), left_handed=False)
    assert topo.corner_tris.shape == (1 + 2 + 3, 3)
    # the pentagon (corners 7..11) is fanned from its first corner
    assert topo.corner_tris[-3:].tolist() == [[7, 8, 9], [7, 9, 10], [7, 10, 11]]


def test_faces_with_fewer_than_three_corners_are_dropped():
    topo = triangulate(np.array([2, 3]), np.arange(5), left_handed=False)
    assert topo.corner_tris.tolist() == [[2, 3, 4]]


def test_left_handed_winding_faces_the_same_way():
    quad = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    keep_r, right = _mesh([4], [0, 1, 2, 3], quad)
    keep_l, left = _mesh([4], [0, 3, 2, 1], quad, orientation=UsdGeom.Tokens.leftHanded)
    for mesh in (right, left):
        arrays = extract_mesh(mesh, Usd.TimeCode.Default(), use_display_color=True)
        normals = _tri_normals(arrays.positions, arrays.indices)
        np.testing.assert_allclose(normals, [[0, 0, 1]] * 2, atol=1e-6)
        np.testing.assert_allclose(arrays.normals, [[0, 0, 1]] * 4, atol=1e-6)


def test_smooth_normals_are_area_weighted_and_unit():
    # a tent: two faces meeting at the ridge; ridge normals point straight up
    points = np.array([[-1, 0, 0], [0, 1, 0], [1, 0, 0], [-1, 0, -1], [0, 1, -1], [1, 0, -1]], float)
    tris = np.array([[0, 1, 4], [0, 4, 3], [1, 2, 4], [2, 5, 4]])
    n = smooth_point_normals(points, tris)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(n[1], [0, 1, 0], atol=1e-12)


@pytest.mark.parametrize("interp", ["constant", "uniform", "vertex", "faceVarying"])
def test_authored_normal_interpolations(interp):
    quad = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    stage, mesh = _mesh([3, 3], [0, 1, 2, 0, 2, 3], quad)
    count = {"constant": 1, "uniform": 2, "vertex": 4, "faceVarying": 6}[interp]
    values = [(0.0, 0.6, 0.8)] * count
    if interp == "uniform":
        values = [(0.0, 0.6, 0.8), (0.6, 0.0, 0.8)]
    mesh.CreateNormalsAttr(Vt.Vec3fArray([Gf.Vec3f(*v) for v in values]))
    mesh.SetNormalsInterpolation(interp)
    arrays = extract_mesh(mesh, Usd.TimeCode.Default(), use_display_color=True)
    corners = arrays.normals[arrays.indices]  # (T, 3, 3)
    if interp == "uniform":
        np.testing.assert_allclose(corners[0], [[0, 0.6, 0.8]] * 3, atol=1e-6)
        np.testing.assert_allclose(corners[1], [[0.6, 0, 0.8]] * 3, atol=1e-6)
    else:
        np.testing.assert_allclose(corners.reshape(-1, 3), [[0, 0.6, 0.8]] * 6, atol=1e-6)


def test_indexed_face_varying_st_and_display_color():
    quad = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    stage, mesh = _mesh([4], [0, 1, 2, 3], quad)
    pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                 UsdGeom.Tokens.faceVarying)
    pv.Set([(0, 0), (1, 0), (1, 1), (0, 1)])
    pv.SetIndices(Vt.IntArray([3, 2, 1, 0]))
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
        "displayColor", Sdf.ValueTypeNames.Color3fArray,
        UsdGeom.Tokens.uniform).Set([(0.2, 0.4, 0.6)])
    arrays = extract_mesh(mesh, Usd.TimeCode.Default(), use_display_color=True)
    assert arrays.positions.shape[0] == 4  # one vertex per corner
    by_point = {tuple(p): tuple(uv) for p, uv in zip(arrays.positions, arrays.uvs, strict=True)}
    assert by_point[(0.0, 0.0, 0.0)] == (0.0, 1.0)  # corner 0 takes st index 3
    assert by_point[(1.0, 1.0, 0.0)] == (1.0, 0.0)
    np.testing.assert_allclose(arrays.colors, [[0.2, 0.4, 0.6, 1.0]] * 4, atol=1e-6)


def test_bad_topology_and_bad_points_skip_the_mesh(capsys):
    quad = [(0, 0, 0), (1, 0, 0), (1, 1, 0)]
    stage, mesh = _mesh([4], [0, 1, 2, 7], quad)
    assert extract_mesh(mesh, Usd.TimeCode.Default(), use_display_color=True) is None
    assert "/M: face counts and indices do not match" in capsys.readouterr().err


def test_wrong_length_primvar_is_ignored_with_warning(capsys):
    quad = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    stage, mesh = _mesh([4], [0, 1, 2, 3], quad)
    mesh.CreateNormalsAttr(Vt.Vec3fArray([Gf.Vec3f(1, 0, 0)] * 3))
    mesh.SetNormalsInterpolation("vertex")
    arrays = extract_mesh(mesh, Usd.TimeCode.Default(), use_display_color=True)
    np.testing.assert_allclose(arrays.normals, [[0, 0, 1]] * 4, atol=1e-6)  # computed instead
    assert "primvar normals has 3 values for 'vertex'" in capsys.readouterr().err


def test_subdivision_meshes_ignore_authored_normals():
    quad = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    stage, mesh = _mesh([4], [0, 1, 2, 3], quad)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.catmullClark)
    mesh.CreateNormalsAttr(Vt.Vec3fArray([Gf.Vec3f(1, 0, 0)] * 4))
    mesh.SetNormalsInterpolation("vertex")
    arrays = extract_mesh(mesh, Usd.TimeCode.Default(), use_display_color=True)
    np.testing.assert_allclose(arrays.normals, [[0, 0, 1]] * 4, atol=1e-6)


def test_nan_points_and_zero_area_faces(capsys):
    from usdrender import log

    log.take_warnings()
    stage, mesh = _mesh([3], [0, 1, 2], [(0, 0, 0), (float("nan"), 0, 0), (0, 1, 0)])
    assert extract_mesh(mesh, Usd.TimeCode.Default(), use_display_color=True) is None
    stage2, mesh2 = _mesh([3, 3], [0, 1, 2, 0, 1, 1], [(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    arrays = extract_mesh(mesh2, Usd.TimeCode.Default(), use_display_color=True)
    assert arrays.indices.shape[0] == 1 and arrays.tri_face.tolist() == [0]
    err = capsys.readouterr().err
    assert "/M: points contain NaN" in err and "/M: 1 zero-area triangle(s) dropped" in err
    assert len(log.bad_input_warnings()) == 2


@pytest.mark.parametrize("left", [False, True])
def test_uniform_faces_triangulate_like_mixed_ones(left):
    fast = triangulate(np.array([4, 4]), np.arange(8), left_handed=left)
    mixed = triangulate(np.array([4, 4, 3]), np.arange(11), left_handed=left)
    np.testing.assert_array_equal(fast.corner_tris, mixed.corner_tris[:4])
    expected = [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]]
    if left:
        expected = [[a, c, b] for a, b, c in expected]
    assert fast.corner_tris.tolist() == expected
    np.testing.assert_array_equal(fast.face_of_corner, [0, 0, 0, 0, 1, 1, 1, 1])


def test_chunked_parallel_extraction_equals_one_batch(monkeypatch, capsys):
    """Large scenes are read in chunks triangulated on worker threads while the next chunk is
    read: the results, and the warnings for broken meshes, are those of one serial batch."""
    from usdrender import log
    from usdrender.scene import meshes

    stage = Usd.Stage.CreateInMemory()
    rng = np.random.default_rng(3)
    requests = []
    for k in range(12):
        mesh = UsdGeom.Mesh.Define(stage, f"/M{k}")
        n = 4 + k
        mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(rng.random((n, 3)).astype(np.float32)))
        counts = [3] * (n - 2) if k % 3 else [4] + [3] * (n - 4)
        indices = np.concatenate([[0, 1, 2, 3] if not k % 3 else [0, 1, 2]] +
                                 [[0, i, i + 1] for i in range(2 if k % 3 else 3, n - 1)])
        if k == 5:
            indices[-1] = 99  # out of range: skipped with a warning
        mesh.CreateFaceVertexCountsAttr(counts)
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(indices.astype(np.int32)))
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        if k == 7:  # a per-corner primvar takes the one-mesh path
            pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray,
                                                         UsdGeom.Tokens.faceVarying)
            pv.Set(Vt.Vec3fArray.FromNumpy(rng.random((len(indices), 3)).astype(np.float32)))
        requests.append((mesh, PrimvarSource("displayColor", (0.5, 0.5, 0.5)), "st"))
    time = Usd.TimeCode.Default()
    log.take_warnings()
    serial = meshes.start_meshes(requests, time)
    serial = [serial.get(i) for i in range(len(requests))]
    serial_warnings = log.take_warnings()
    monkeypatch.setattr(meshes, "_CHUNK_FACES", 5)
    monkeypatch.setattr(meshes, "_WORKERS", 2)
    # each chunk starts on the pool as soon as it is read; asked last first, the answers wait
    # for the chunks they are in
    chunked = meshes.start_meshes(requests, time)
    chunked = [chunked.get(i) for i in reversed(range(len(requests)))][::-1]
    assert sorted(log.take_warnings()) == sorted(serial_warnings)
    assert any("/M5" in w for w in serial_warnings)
    assert serial[5] is None and chunked[5] is None
    for a, b in zip(serial, chunked, strict=True):
        if a is None:
            continue
        for field in ("positions", "normals", "uvs", "colors", "indices", "tri_face"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
