"""The split-sum BRDF table (Karis 2013) for shaders/common/brdf.glsl's specular lobe, in numpy.

For the UsdPreviewSurface lobe F * G * D / (4 n.l n.v) with F = F0 + (F90 - F0) Fc,
Fc = (1 - v.h)^5, the directional albedo under a uniform white environment is F0 * A + F90 * B
with

    A(n.v, r) = integral of (1 - Fc) G D / (4 n.l n.v) n.l dl,
    B(n.v, r) = integral of       Fc G D / (4 n.l n.v) n.l dl.

D is GGX with alpha = r^2, G Smith-Schlick with k = alpha / 2, as brdf.glsl, exactly as the
specification says whichever `specular` lobe a pass shades lights with: Storm's dome light
uses such a table too (its DomeLight.BRDF integrates G v.h / (n.h n.v), no epsilon), and the
epsilon Storm adds to D for its lights would make a smooth surface reflect (1 + 0.001 / alpha^2)
times its environment (11x at roughness 0.1).

The third channel is the diffuse lobe's Fresnel loss: C(n.v) = (1 / pi) integral of Fc(v.h)
n.l dl over the cosine hemisphere, so that brdf.glsl's diffuse d (1 - F) integrates to
d E ((1 - F0) - (F90 - F0) C) under an environment of irradiance E.

Texel (i, j) holds n.v = (i + 0.5) / N and r = (j + 0.5) / N: sampled linearly at
(n.v, roughness), clamped at the edges. Integrated on a product grid mapped through the
inverse CDFs of D (for A and B) and of the cosine (for C)."""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import moderngl

LUT_SIZE = 64
LUT_PATH = Path(__file__).resolve().parents[1] / "data" / "brdf_lut.npz"
POLAR, AZIMUTH = 256, 8  # 2048 points per texel: A within 3e-3 of a 1024 x 512 grid


def _grid(polar: int, azimuth: int) -> tuple[np.ndarray, np.ndarray]:
    """A midpoint product grid on [0, 1)^2 (polar x azimuth points): at grazing angles the
    integrands have a kink at n.l = 0, where this converges faster than Hammersley points."""
    x1 = (np.arange(polar, dtype=np.float32) + 0.5) / polar
    x2 = (np.arange(azimuth, dtype=np.float32) + 0.5) / azimuth
    a, b = np.meshgrid(x1, x2, indexing="ij")
    return a.ravel(), b.ravel()


def _view(n_dot_v: np.ndarray) -> np.ndarray:
    return np.stack([np.sqrt(1.0 - n_dot_v**2), np.zeros_like(n_dot_v), n_dot_v], axis=-1)


def specular_terms(n_dot_v: np.ndarray, roughness: float, polar: int = POLAR, azimuth: int = AZIMUTH):
    """A and B (see the module) at the given n.v for one roughness."""
    alpha = np.float32(roughness * roughness)
    a2 = alpha * alpha
    x1, x2 = _grid(polar, azimuth)
    cos_h = np.sqrt((1.0 - x1) / (1.0 + (a2 - 1.0) * x1))
    sin_h = np.sqrt(1.0 - cos_h**2)
    # the integrand is symmetric about the plane of n and v: half the azimuths suffice
    h = np.stack([sin_h * np.cos(np.pi * x2), sin_h * np.sin(np.pi * x2), cos_h], -1)
    v = _view(n_dot_v.astype(np.float32))[:, None, :]  # (V, 1, 3)
    v_dot_h = np.sum(v * h[None], axis=-1)  # (V, S)
    n_dot_l = np.maximum(2.0 * v_dot_h * cos_h[None] - v[..., 2], 0.0)
    nv = v[..., 2]
    k = alpha / 2.0
    g = (nv / (nv * (1 - k) + k)) * (n_dot_l / (n_dot_l * (1 - k) + k))
    # f n.l / pdf, with pdf(l) = D n.h / (4 v.h): D and 4 n.l cancel
    weight = np.where(n_dot_l > 0.0, g * v_dot_h / (nv * cos_h[None]), 0.0)
    fc = np.clip(1.0 - v_dot_h, 0.0, 1.0) ** 5
    return (weight * (1.0 - fc)).mean(axis=1), (weight * fc).mean(axis=1)


def diffuse_fresnel(n_dot_v: np.ndarray, polar: int = POLAR, azimuth: int = AZIMUTH) -> np.ndarray:
    """C(n.v) of the module: the cosine-weighted mean of Fc(v.h)."""
    x1, x2 = _grid(polar, azimuth)
    r = np.sqrt(x1)
    light = np.stack([r * np.cos(np.pi * x2), r * np.sin(np.pi * x2), np.sqrt(1 - x1)], -1)
    v = _view(n_dot_v.astype(np.float32))[:, None, :]
    h = v + light[None]
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    v_dot_h = np.sum(v * h, axis=-1)
    return (np.clip(1.0 - v_dot_h, 0.0, 1.0) ** 5).mean(axis=1)


def compute_brdf_lut(size: int = LUT_SIZE, polar: int = POLAR, azimuth: int = AZIMUTH) -> np.ndarray:
    """(size, size, 3) float32, row j = roughness (j + 0.5) / size, column i = n.v: A, B, C."""
    centres = (np.arange(size) + 0.5) / size
    out = np.empty((size, size, 3), dtype=np.float32)
    out[..., 2] = diffuse_fresnel(centres, polar, azimuth)[None, :]
    for j, roughness in enumerate(centres):
        out[j, :, 0], out[j, :, 1] = specular_terms(centres, float(roughness), polar, azimuth)
    return out


@cache
def brdf_lut() -> np.ndarray:
    """The table as shipped (usdrender/data/brdf_lut.npz, written by ``python -m
    usdrender.gpu.brdf_lut``): integrating it costs about half a second, which every process's
    first dome would pay; tests/scene/test_envmap.py checks it against compute_brdf_lut()."""
    with np.load(LUT_PATH) as data:
        return data["table"].astype(np.float32)


def brdf_texture(ctx: moderngl.Context) -> moderngl.Texture:
    """The shipped table as an RGBA32F texture of ``ctx`` (a moderngl context): A, B, C and 1,
    clamped at the edges, sampled linearly at (n.v, roughness) as the shaders read it (the
    domes' split sum, common/ibl.glsl, and the indirect light's, common/indirect.glsl)."""
    lut = brdf_lut()
    padded = np.concatenate([lut, np.ones(lut.shape[:2] + (1,), np.float32)], axis=-1)
    texture = ctx.texture(lut.shape[1::-1], 4, padded.tobytes(), dtype="f4")
    texture.repeat_x = texture.repeat_y = False
    return texture


if __name__ == "__main__":
    np.savez_compressed(LUT_PATH, table=compute_brdf_lut())
    print(f"wrote {LUT_PATH}")
