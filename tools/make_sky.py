"""Write scenes/sky.exr, the default scene's environment: an analytic clear sky in the UsdLux
lat-long layout (usdrender/scene/envmap.py), half float, scene-linear Rec.709.

The model is a simple one, not a physical sky: a zenith-to-horizon gradient that brightens
toward the horizon, a glow around the sun (two exponential falloffs of the angle to it), a small
sun disc, and below the horizon a grey ground that fades in over a few degrees of haze. The sun's
direction is read from the stage's DistantLight so that the glow sits where that light comes
from; the disc is wider than the real sun (so a 256-texel map resolves it) and deliberately
dim (about 2 % of the DistantLight's irradiance): the DistantLight is the sun's light.

    python tools/make_sky.py [--stage scenes/default.usda] [--sun /World/Lights/Sun]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
from pxr import Gf, Usd, UsdGeom

from usdrender.scene.envmap import latlong_directions

REPO = Path(__file__).resolve().parents[1]
ZENITH = np.array([0.05, 0.11, 0.26])
HORIZON = np.array([0.30, 0.34, 0.38])
GROUND = np.array([0.20, 0.18, 0.16])  # a sunlit grey ground, near the floor below it
GLOW = np.array([1.0, 0.8, 0.55])
SUN_DISC_RADIUS = np.radians(1.5)
SUN_DISC_RADIANCE = np.array([22.0, 20.0, 17.0])


def sun_direction(stage_path: Path, light: str) -> np.ndarray:
    """Unit vector toward the light (it travels along its local -Z)."""
    stage = Usd.Stage.Open(str(stage_path))
    prim = stage.GetPrimAtPath(light)
    if not prim:
        raise SystemExit(f"{stage_path}: no prim {light}")
    world = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default())
    travel = world.TransformDir(Gf.Vec3d(0.0, 0.0, -1.0)).GetNormalized()
    return -np.array(travel)


def sky(width: int, height: int, sun: np.ndarray) -> np.ndarray:
    d = latlong_directions(width, height)
    up = d[..., 1:2]
    t = (1.0 - np.clip(up, 0.0, 1.0)) ** 4
    above = ZENITH * (1.0 - t) + HORIZON * t
    gamma = np.arccos(np.clip(d @ sun, -1.0, 1.0))[..., None]
    above = above + GLOW * (0.5 * np.exp(-gamma / 0.1) + 0.12 * np.exp(-gamma / 0.6))
    above = np.where(gamma < SUN_DISC_RADIUS, SUN_DISC_RADIANCE, above)
    haze = np.clip(-up / np.radians(4.0), 0.0, 1.0)
    below = HORIZON * (1.0 - haze) + GROUND * haze
    return np.where(up >= 0.0, above, below).astype(np.float32)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stage", default=str(REPO / "scenes" / "default.usda"))
    parser.add_argument("--sun", default="/World/Lights/Sun", help="the DistantLight to follow")
    parser.add_argument("--width", type=int, default=256)
    parser.add_argument("--out", default=str(REPO / "scenes" / "sky.exr"))
    args = parser.parse_args()
    pixels = sky(args.width, args.width // 2, sun_direction(Path(args.stage), args.sun))
    spec = oiio.ImageSpec(args.width, args.width // 2, 3, "half")
    spec.channelnames = ("R", "G", "B")
    spec.attribute("compression", "zip")
    spec.attribute("oiio:ColorSpace", "lin_rec709")
    spec.attribute("Software", "usdrender tools/make_sky.py")
    out = oiio.ImageOutput.create(args.out)
    if out is None or not out.open(args.out, spec):
        raise SystemExit(f"{args.out}: {oiio.geterror()}")
    out.write_image(pixels)
    out.close()
    print(f"wrote {args.out} ({args.width}x{args.width // 2}), sun toward "
          f"{np.round(sun_direction(Path(args.stage), args.sun), 3).tolist()}")


if __name__ == "__main__":
    main()
