"""The wheel carries the GLSL, the built-in pipelines and the LTC tables, so an installed copy
finds them."""

import subprocess
import sys
import zipfile

from helpers.stages import REPO


def test_wheel_ships_shaders_and_pipelines(tmp_path):
    subprocess.run([sys.executable, "-m", "hatchling", "build", "-t", "wheel", "-d", str(tmp_path)],
                   cwd=REPO, check=True, capture_output=True, timeout=300)
    (wheel,) = tmp_path.glob("usdrender-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = {p.relative_to(REPO).as_posix() for p in (REPO / "shaders").rglob("*.*")}
    for path in shipped:
        assert f"usdrender/{path}" in names
    assert "usdrender/pipelines/default.yaml" in names and "usdrender/pipelines/forward.yaml" in names
    for lobe in ("spec", "storm"):  # read by usdrender/gpu/light_textures.py
        assert f"usdrender/data/ltc_{lobe}.npz" in names
    assert "usdrender/data/brdf_lut.npz" in names  # read by usdrender/gpu/brdf_lut.py
