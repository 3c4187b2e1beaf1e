"""Extraction's output, array by array, against what it gave before the speed work of issue 21
(main at d7111d3): the default scene, a small instanced stage and a stage of meshes with mixed
face counts, holes, authored and unauthored normals and primvars of every interpolation.

The arrays are in tests/golden/extraction.npz, written by main's code:
    PYTHONPATH=<main's tree> python tests/scene/test_extraction_unchanged.py --write
Rewrite them only for a change meant to alter what extraction gives, never for a speed-up.
Floats are compared to float32 precision (a CPU with other SIMD paths may round differently),
everything else exactly."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

GOLDEN = Path(__file__).resolve().parents[1] / "golden" / "extraction.npz"

MIXED = """#usda 1.0
(
    upAxis = "Y"
)

def Xform "World" {
    color3f[] primvars:displayColor = [(0.2, 0.4, 0.6)]  # inherited where a mesh has none

    def Mesh "Mixed" {
        int[] faceVertexCounts = [3, 4, 5, 4, 3, 6]
        int[] faceVertexIndices = [0, 1, 2,  1, 3, 4, 2,  3, 5, 6, 7, 4,  5, 8, 9, 6,  8, 10, 9,
                                   10, 11, 12, 13, 14, 9]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (0.5, 1, 0), (2, 0, 0.1), (1.5, 1, 0), (3, 0, 0),
                            (3.2, 0.6, 0.2), (2.6, 1.2, 0), (4, 0, 0), (4, 1, 0.3), (5, 0, 0),
                            (5.5, 0.5, 0), (5.6, 1.1, 0.4), (5, 1.6, 0), (4.4, 1.4, 0.1)]
        int[] holeIndices = [2]
        uniform token subdivisionScheme = "none"
        texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (interpolation = "faceVarying")
        int[] primvars:st:indices = [0, 1, 2,  0, 1, 2, 3,  0, 1, 2, 3, 0,  1, 2, 3, 0,  1, 2, 3,
                                     0, 1, 2, 3, 0, 1]
        float[] primvars:displayOpacity = [1, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1, 0.15,
                                           0.25, 0.35, 0.45, 0.55] (interpolation = "vertex")
    }

    def Mesh "VertexNormals" {
        double3 xformOp:translate = (0, 3, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
        int[] faceVertexCounts = [4, 4]
        int[] faceVertexIndices = [0, 1, 4, 3, 1, 2, 5, 4]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (2, 0, 0.5), (0, 1, 0), (1, 1, 0.2), (2, 1, 0.5)]
        normal3f[] normals = [(0, 0, 1), (0, 0.1, 1), (0.3, 0, 1), (0, 0, 2), (0, 0, 1), (1, 1, 1)] (
            interpolation = "vertex")
        uniform token subdivisionScheme = "none"
        color3f[] primvars:displayColor = [(1, 0, 0), (0, 1, 0)] (interpolation = "uniform")
    }

    def Mesh "FaceVaryingNormals" {
        double3 xformOp:translate = (3, 3, 0)
        float3 xformOp:scale = (1, -1, 1)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"]
        uniform token orientation = "leftHanded"
        int[] faceVertexCounts = [3, 5]
        int[] faceVertexIndices = [0, 1, 2, 1, 3, 4, 5, 2]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (2, 0, 0), (2.5, 1, 0.2), (1.5, 1.5, 0)]
        normal3f[] primvars:normals = [(0, 0, 1), (0, 0, 1), (0, 0.2, 1), (0.1, 0, 1), (0, 0, 1),
                                       (0, 0, 3), (0.2, 0.2, 1), (0, 0, 1)] (
            interpolation = "faceVarying")
        uniform token subdivisionScheme = "none"
        color3f[] primvars:displayColor = [(0.9, 0.5, 0.1)] (interpolation = "constant")
    }

    def Mesh "Degenerate" {
        double3 xformOp:translate = (0, -3, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
        int[] faceVertexCounts = [3, 3, 4]
        int[] faceVertexIndices = [0, 1, 2, 0, 1, 3, 1, 4, 5, 2]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (2, 0, 0), (1, 1, 0), (0, 2, 0)]
        uniform token subdivisionScheme = "none"
        color3f[] primvars:displayColor = [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (0, 1, 1),
                                           (1, 0, 1)] (interpolation = "vertex")
    }

    def Mesh "Triangles" {
        double3 xformOp:translate = (-3, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
        int[] faceVertexCounts = [3, 3, 3]
        int[] faceVertexIndices = [0, 1, 2, 2, 1, 3, 3, 1, 4]
        point3f[] points = [(0, 0, 0), (1, 0, 0.3), (0, 1, 0), (1, 1, 0.6), (2, 0.5, -0.2)]
        uniform token subdivisionScheme = "none"
    }

    def Mesh "LeftQuads" {
        double3 xformOp:translate = (-3, -3, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
        uniform token orientation = "leftHanded"
        bool doubleSided = true
        int[] faceVertexCounts = [4, 4]
        int[] faceVertexIndices = [0, 3, 4, 1, 1, 4, 5, 2]
        point3f[] points = [(0, 0, 0), (1, 0, 0.2), (2, 0, 0), (0, 1, 0.1), (1, 1, 0.4), (2, 1, 0)]
        uniform token subdivisionScheme = "none"
    }

    def Mesh "Cage" {
        double3 xformOp:translate = (-3, 3, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
        int[] faceVertexCounts = [4, 4]
        int[] faceVertexIndices = [0, 1, 4, 3, 1, 2, 5, 4]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (2, 0, 0.5), (0, 1, 0), (1, 1, 0.2), (2, 1, 0.5)]
        normal3f[] normals = [(1, 0, 0), (1, 0, 0), (1, 0, 0), (1, 0, 0), (1, 0, 0), (1, 0, 0)] (
            interpolation = "vertex")
    }
}

def DistantLight "Sun" {
}
"""

INSTANCED = """#usda 1.0
(
    upAxis = "Y"
)

def Xform "World" {
    def PointInstancer "Field" {
        rel prototypes = [</World/Field/Protos/Tri>, </World/Field/Protos/Quad>]
        int[] protoIndices = [0, 1, 1, 0, 1]
        point3f[] positions = [(0, 0, 0), (2, 0, 0), (0, 2, 1), (-2, 1, 0), (1, -2, 0.5)]
        quath[] orientations = [(1, 0, 0, 0), (0.7071, 0, 0.7071, 0), (1, 0, 0, 0),
                                (0.9239, 0.3827, 0, 0), (1, 0, 0, 0)]
        float3[] scales = [(1, 1, 1), (0.5, 0.5, 0.5), (1, 2, 1), (1, 1, 1), (1.5, 1, 1)]
        color3f[] primvars:displayColor = [(0.3, 0.6, 0.9)]

        def Scope "Protos" {
            def Mesh "Tri" {
                double3 xformOp:translate = (0, 0.25, 0)
                uniform token[] xformOpOrder = ["xformOp:translate"]
                int[] faceVertexCounts = [3]
                int[] faceVertexIndices = [0, 1, 2]
                point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
                uniform token subdivisionScheme = "none"
            }
            def Mesh "Quad" {
                int[] faceVertexCounts = [4]
                int[] faceVertexIndices = [0, 1, 2, 3]
                point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0.2), (0, 1, 0)]
                uniform token subdivisionScheme = "none"
            }
        }
    }

    def Xform "A" (
        instanceable = true
        references = </Asset>
    ) {
        double3 xformOp:translate = (4, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
    def Xform "B" (
        instanceable = true
        references = </Asset>
    ) {
        double3 xformOp:translate = (4, 3, 0)
        float xformOp:rotateZ = 30
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateZ"]
        color3f[] primvars:displayColor = [(0.8, 0.1, 0.1)]
    }
}

class Xform "Asset" {
    def Mesh "Body" {
        float3 xformOp:scale = (1, 2, 1)
        uniform token[] xformOpOrder = ["xformOp:scale"]
        int[] faceVertexCounts = [4, 3]
        int[] faceVertexIndices = [0, 1, 2, 3, 1, 4, 2]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0.5, 0.3)]
        uniform token subdivisionScheme = "none"
    }
}

def DistantLight "Sun" {
}
"""


def _scenes(folder: Path) -> dict:
    """The stages' scenes as extraction gives them (the default scene's shared with
    test_scene_stage: extracted once)."""
    from helpers.stages import default_scene_extracted

    from usdrender import log
    from usdrender.scene import extract_scene, open_stage, resolve_time

    scenes = {"default": default_scene_extracted()}
    for name, text in (("mixed", MIXED), ("instanced", INSTANCED)):
        (folder / f"{name}.usda").write_text(text)
        stage = open_stage(str(folder / f"{name}.usda"))
        scenes[name] = extract_scene(stage, resolve_time(stage, None))
    log.take_warnings()
    return scenes


def _arrays(scene) -> dict[str, np.ndarray]:
    """Every array of an extracted scene, by stage-independent names."""
    out = {"bounds": np.array(scene.bounds), "camera": np.asarray(scene.camera.world),
           "clipping": np.array([scene.camera.near, scene.camera.far])}
    for mesh in sorted(scene.meshes, key=lambda m: m.path):
        for field in ("positions", "normals", "uvs", "colors", "indices", "instances", "tri_face",
                      "instance_labels", "name_index", "instance_primvars"):
            value = getattr(mesh, field)
            if value is not None:
                out[f"{mesh.path}:{field}"] = np.asarray(value)
        out[f"{mesh.path}:groups"] = np.array([(g.start, g.count, g.material, g.primvars)
                                               for g in mesh.groups])
        out[f"{mesh.path}:flags"] = np.array([mesh.double_sided, mesh.instance_primvar_mask])
    return out


def _all_arrays() -> dict[str, np.ndarray]:
    with tempfile.TemporaryDirectory() as tmp:
        return {f"{name}|{key}": value for name, scene in _scenes(Path(tmp)).items()
                for key, value in _arrays(scene).items()}


SAME_AS = "same_as"  # (key, key of the equal array stored) for the arrays stored once


def _stored(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The arrays with each repeated one stored once (the default scene's spheres share their
    tessellation: the golden stays within tests/golden's size limit)."""
    first: dict[bytes, str] = {}
    out, same = {}, []
    for key, value in arrays.items():
        digest = value.dtype.str.encode() + str(value.shape).encode() + value.tobytes()
        if digest in first:
            same.append((key, first[digest]))
        else:
            first[digest] = key
            out[key] = value
    out[SAME_AS] = np.array(same, dtype=str).reshape(-1, 2)
    return out


def _golden() -> dict[str, np.ndarray]:
    with np.load(GOLDEN) as stored:
        arrays = {key: stored[key] for key in stored.files if key != SAME_AS}
        for key, original in stored[SAME_AS]:
            arrays[str(key)] = arrays[str(original)]
    return arrays


def test_extraction_gives_what_it_gave():
    got = _all_arrays()
    golden = _golden()
    assert sorted(got) == sorted(golden)
    for key, want in golden.items():
        assert got[key].shape == want.shape and got[key].dtype == want.dtype, key
        if want.dtype.kind == "f":
            np.testing.assert_allclose(got[key], want, rtol=1e-6, atol=1e-7, err_msg=key)
        else:
            np.testing.assert_array_equal(got[key], want, err_msg=key)


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # helpers, as conftest.py adds it
    if sys.argv[1:] != ["--write"]:
        sys.exit(f"usage: {sys.argv[0]} --write  (rewrites {GOLDEN})")
    arrays = _all_arrays()
    np.savez_compressed(GOLDEN, **_stored(arrays))
    print(f"{GOLDEN}: {len(arrays)} arrays")
