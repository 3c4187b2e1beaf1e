"""Multi-layer EXR: per-channel types with exact uint32 and float32 bits, Nuke's layer names,
`--aov-file single` against a file per AOV, and a RenderProduct's vars in one file."""

from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from usdrender.output.images import write_exr
from usdrender.output.layers import Layer, assemble
from usdrender.passes.base import AovImage, AovSpec


def _read(path: Path, name: str, kind) -> np.ndarray:
    inp = oiio.ImageInput.open(str(path))
    names = inp.spec().channelnames
    i = names.index(name)
    pixels = inp.read_image(0, 0, i, i + 1, kind)[..., 0]
    inp.close()
    return pixels


@pytest.mark.parametrize("compression", ["zip", "zips", "none", "piz", "dwaa"])
def test_mixed_types_round_trip_bit_exact(tmp_path, compression):
    rng = np.random.default_rng(7)
    h, w = 37, 29  # not a multiple of zip's 16 lines
    ids = rng.integers(0, 2**32, (h, w), dtype=np.uint64).astype(np.uint32)
    ids[0, :3] = (0, 0xFFFFFFFF, 2**24 + 1)  # 2**24 + 1 is the first id float32 cannot hold
    crypto = rng.integers(0, 2**32, (h, w), dtype=np.uint64).astype(np.uint32).view(np.float32)
    # Cryptomatte IDs are never NaN or Inf (the hash's exponent is kept off all ones)
    crypto = np.where(np.isfinite(crypto), crypto, np.float32(0.5))
    colour = rng.standard_normal((h, w)).astype(np.float32)
    pixels = np.stack([colour, crypto, ids.view(np.float32)], -1)
    path = tmp_path / "m.exr"
    write_exr(path, pixels, ("R", "CryptoObject00.R", "primId"), compression=compression,
              formats=("half", "float", "uint32"), metadata={"usdrender:stage": "s.usda"})
    spec = oiio.ImageInput.open(str(path)).spec()
    types = dict(zip(spec.channelnames, (str(f) for f in spec.channelformats), strict=True))
    assert types == {"R": "half", "CryptoObject00.R": "float", "primId": "uint"}
    assert spec.getattribute("usdrender:stage") == "s.usda"
    assert np.array_equal(_read(path, "primId", oiio.TypeUInt), ids)
    assert np.array_equal(_read(path, "CryptoObject00.R", oiio.TypeFloat).view(np.uint32),
                          crypto.view(np.uint32))
    assert np.array_equal(_read(path, "R", oiio.TypeFloat), colour.astype(np.float16).astype(np.float32))
    if compression in ("piz", "dwaa"):  # a file with integers is written lossless and patchable
        assert spec.getattribute("compression") == "zip"


def test_long_channel_names_keep_exact_ids(tmp_path):
    ids = np.arange(2**32 - 48, 2**32, dtype=np.uint64).astype(np.uint32).reshape(6, 8)
    long_name = "a_user_pass_with_a_long_layer_name.R"  # over 31 characters: OpenEXR's long names
    pixels = np.stack([np.full((6, 8), 0.25, np.float32), ids.view(np.float32)], -1)
    write_exr(tmp_path / "l.exr", pixels, (long_name, "primId"), formats=("half", "uint32"))
    assert np.array_equal(_read(tmp_path / "l.exr", "primId", oiio.TypeUInt), ids)
    assert (_read(tmp_path / "l.exr", long_name, oiio.TypeFloat) == 0.25).all()


def test_uint_only_file(tmp_path):
    ids = np.arange(2**32 - 64, 2**32, dtype=np.uint64).astype(np.uint32).reshape(8, 8)
    write_exr(tmp_path / "primId.exr", ids[..., None].view(np.float32), ("primId",), "uint32")
    assert np.array_equal(_read(tmp_path / "primId.exr", "primId", oiio.TypeUInt), ids)


def _layer(name, channels, kind="colour", precision="half", dtype=np.float32):
    pixels = np.ones((2, 3, len(channels)), dtype)
    return Layer(name, AovImage(name, pixels, channels, precision),
                 AovSpec(name, channels, kind, precision if precision != "uint32" else "float"), None)


def test_layer_names_as_nuke_reads_them():
    layers = [_layer("beauty", ("R", "G", "B", "A")), _layer("depth", ("Z",), "depth", "float"),
              _layer("normal", ("N.x", "N.y", "N.z"), "data"), _layer("albedo", ("R", "G", "B", "A")),
              _layer("ssao", ("ao",), "data"), _layer("primId", ("primId",), "data", dtype=np.uint32),
              _layer("N2", ("N.x", "N.y", "N.z"), "data")]
    pixels, channels, formats, by_layer = assemble(layers, "half")
    assert by_layer == {"beauty": ["R", "G", "B", "A"], "depth": ["Z"], "normal": ["N.x", "N.y", "N.z"],
                        "albedo": ["albedo.R", "albedo.G", "albedo.B", "albedo.A"], "ssao": ["ssao.ao"],
                        "primId": ["primId"], "N2": ["N2.x", "N2.y", "N2.z"]}
    assert dict(zip(channels, formats, strict=True))["Z"] == "float"
    assert dict(zip(channels, formats, strict=True))["primId"] == "uint32"
    assert pixels[..., channels.index("primId")].view(np.uint32).max() == 1  # bits, not 1.0f
    assert pixels.shape == (2, 3, len(channels)) and len(set(channels)) == len(channels)


@pytest.mark.gl
def test_aov_file_single_holds_what_per_aov_writes(render_to, stage_dir):
    from helpers.stages import write_stage

    from usdrender.output.images import read_image

    stage = write_stage(stage_dir, 'def Sphere "Ball" {\n    double radius = 1\n}\n')
    aovs = ["aovs=[depth,normal,albedo,position]"]
    per, per_manifest = render_to(stage, resolution="24x16", overrides=aovs)
    single, manifest = render_to(stage, resolution="24x16", overrides=aovs, aov_file="single")
    assert sorted(p.name for p in single.iterdir()) == ["beauty.png", "render.exr", "render.json"]
    record = next(f for f in manifest["files"] if f["file"] == "render.exr")
    assert record["layers"]["albedo"] == ["albedo.R", "albedo.G", "albedo.B", "albedo.A"]
    assert record["channel_types"]["Z"] == "float" and record["channel_types"]["R"] == "half"
    layered, names, _ = read_image(single / "render.exr")
    own_order = {f["aov"]: f["channels"] for f in per_manifest["files"] if "aov" in f}
    for aov, channels in record["layers"].items():
        pixels, own, _ = read_image(per / f"{aov}.exr")
        for mine, theirs in zip(channels, own_order[aov], strict=True):
            assert np.array_equal(layered[..., names.index(mine)], pixels[..., own.index(theirs)]), mine
    assert (single / "beauty.png").read_bytes() == (per / "beauty.png").read_bytes()


def test_aov_file_takes_single_or_per_aov(tmp_path):
    from helpers.cli import invoke

    from usdrender.resources import data_dir

    stage = data_dir("scenes") / "default.usda"
    result = invoke("render", stage, "-o", tmp_path / "out", "--aov-file", "one")
    assert result.returncode == 2 and "--aov-file one: expected per-aov or single" in result.stderr
    assert not (tmp_path / "out").exists()
