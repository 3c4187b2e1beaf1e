"""UsdLux SphereLight and DistantLight to radiometric point and directional lights.

Units follow UsdLux: emitted radiance L = intensity * 2^exposure * color (* blackbody colour).
- SphereLight: a sphere of radius r and radiance L (divided by its area 4 pi r^2 when
  ``normalize``) seen from outside delivers E = L pi r^2 cos / d^2, so it becomes a point light of
  intensity I = L pi r^2 (I = L / 4 when normalized).
- DistantLight: a disc of half-angle t = angle / 2 delivers E = L pi sin^2(t) (E = L when
  normalized or when the angle is 0), per the UsdLux quantities clarification.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from pxr import Gf, Usd, UsdGeom, UsdLux

from usdrender import log
from usdrender.scene.types import DEFAULT_CUTOFF, DISTANT, SPHERE, Light, LightSet  # noqa: F401


@lru_cache(maxsize=256)
def blackbody_rgb(kelvin: float) -> tuple[float, float, float]:
    """Linear Rec.709 colour of a Planckian radiator, normalised to luminance 1."""
    import warnings

    with warnings.catch_warnings():  # colour warns at import about optional SciPy/Matplotlib
        warnings.simplefilter("ignore")
        import colour

    xy = colour.temperature.CCT_to_xy(float(kelvin), method="Kang 2002")
    rgb = colour.XYZ_to_RGB(colour.xy_to_XYZ(xy), colour.RGB_COLOURSPACES["ITU-R BT.709"])
    rgb = np.maximum(np.asarray(rgb, dtype=np.float64), 0.0)
    luminance = float(np.dot(rgb, [0.2126, 0.7152, 0.0722]))
    return tuple(float(c) for c in rgb / luminance)


def _emission(light: UsdLux.LightAPI, time: Usd.TimeCode) -> tuple[float, tuple[float, float, float]]:
    intensity = float(light.GetIntensityAttr().Get(time) or 0.0)
    exposure = float(light.GetExposureAttr().Get(time) or 0.0)
    color = np.asarray(light.GetColorAttr().Get(time) or (1.0, 1.0, 1.0), dtype=np.float64)
    if light.GetEnableColorTemperatureAttr().Get(time):
        color = color * blackbody_rgb(float(light.GetColorTemperatureAttr().Get(time) or 6500.0))
    return intensity * 2.0**exposure, tuple(float(c) for c in color)


def extract_light(prim: Usd.Prim, time: Usd.TimeCode, xforms: UsdGeom.XformCache) -> Light | None:
    path = str(prim.GetPath())
    api = UsdLux.LightAPI(prim)
    scale, color = _emission(api, time)
    normalize = bool(api.GetNormalizeAttr().Get(time))
    world = xforms.GetLocalToWorldTransform(prim)
    if prim.IsA(UsdLux.SphereLight):
        sphere = UsdLux.SphereLight(prim)
        radius = float(sphere.GetRadiusAttr().Get(time) or 0.0)
        radius *= abs(world.ExtractRotationMatrix().GetDeterminant()) ** (1.0 / 3.0)
        radiant = scale / 4.0 if normalize else scale * math.pi * radius * radius
        pos = world.ExtractTranslation()
        return Light(path, SPHERE, color, radiant, position=tuple(pos), radius=radius)
    if prim.IsA(UsdLux.DistantLight):
        angle = float(UsdLux.DistantLight(prim).GetAngleAttr().Get(time) or 0.0)
        half = math.radians(angle) / 2.0
        radiant = scale if (normalize or half <= 0.0) else scale * math.pi * math.sin(half) ** 2
        d = world.TransformDir(Gf.Vec3d(0.0, 0.0, -1.0)).GetNormalized()
        return Light(path, DISTANT, color, radiant, direction=tuple(d))
    log.warn(f"{path}: {prim.GetTypeName()} is not supported yet; light skipped")
    return None


def light_range(intensity: np.ndarray, cutoff: float) -> np.ndarray:
    """Influence radius R of sphere lights of (N, 3) intensities I (W/sr per colour channel):
    where the brightest channel's irradiance I / d^2 falls to ``cutoff``. numpy twin of
    shaders/common/light_range.glsl."""
    return np.sqrt(np.max(intensity, axis=-1) / cutoff)


def range_window(d2: np.ndarray, range2: np.ndarray) -> np.ndarray:
    """Karis's window saturate(1 - (d/R)^4)^2 on top of the inverse-square falloff."""
    x = d2 / np.maximum(range2, 1e-30)
    return np.clip(1.0 - x * x, 0.0, 1.0) ** 2


def headlight(view_dir: np.ndarray) -> Light:
    """A camera light: a distant light along the view, irradiance pi (white Lambert reads 1)."""
    d = view_dir / np.linalg.norm(view_dir)
    return Light("<headlight>", DISTANT, (1.0, 1.0, 1.0), math.pi, direction=tuple(float(c) for c in d))


def drop_invalid(lights: LightSet) -> LightSet:
    """Lights every lighting mode can evaluate: a non-finite intensity, colour or transform, or
    a sphere light of non-positive radius, is skipped with a warning naming it (vectorized, so
    it is cheap for 100,000 lights)."""
    def finite(a: np.ndarray) -> np.ndarray:
        return np.isfinite(a).reshape(len(lights), -1).all(axis=1) if len(lights) else \
            np.zeros(0, dtype=bool)

    reasons = {  # a broken transform also spoils the radius and intensity: name it first
        "non-finite transform": ~(finite(lights.position) & finite(lights.direction)
                                  & finite(lights.radius)),
        "non-finite intensity or colour": ~(finite(lights.radiant) & finite(lights.color)),
        "non-positive radius": (lights.kind == SPHERE) & ~(lights.radius > 0.0),
    }
    bad = np.zeros(len(lights), dtype=bool)
    for reason, mask in reasons.items():
        mask = mask & ~bad  # one warning per light, for its first problem
        for i in np.flatnonzero(mask):
            log.warn(f"{lights.paths[i]}: {reason}; light skipped", True)
        bad |= mask
    return lights.select(~bad) if bad.any() else lights
