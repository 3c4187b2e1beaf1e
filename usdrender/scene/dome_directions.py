"""The directions a dome's occlusion is sampled along (docs/lights.md, "Occlusion"): numpy only.

A fixed, deterministic set of unit directions over the whole sphere, each with a weight, so
that Σ wᵢ f(dᵢ) estimates ∫ L(ω) f(ω) dω / ∫ L dω·(4π)⁻¹ for the dome's luminance L: part of
them is a spherical Fibonacci set (uniform: every part of the sky gets some, which a
reflection below the horizon needs), the rest is importance-sampled from the luminance of the
dome's lat-long (a Hammersley set through its marginal and conditional CDFs, so the samples
are stratified). Weights are the multi-sample balance heuristic L(dᵢ) / Σₖ nₖ pₖ(dᵢ),
normalized to a mean of 1. An untextured dome is constant: only the uniform set."""

from __future__ import annotations

import math

import numpy as np

from usdrender.scene.envmap import direction_to_latlong, halve_latlong, latlong_direction, texel_solid_angles

REC709_LUMA = np.array([0.2126, 0.7152, 0.0722])
UNIFORM_SHARE = 0.25  # of the directions, for a textured dome
MAX_CDF_WIDTH = 256  # the luminance is averaged down to this width before its CDF


def fibonacci_sphere(count: int) -> np.ndarray:
    """(count, 3) near-uniform unit directions (the spherical Fibonacci lattice), +Y the pole."""
    i = np.arange(count) + 0.5
    y = 1.0 - 2.0 * i / count
    r = np.sqrt(np.maximum(0.0, 1.0 - y * y))
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    return np.stack([r * np.cos(phi), y, r * np.sin(phi)], axis=-1)


def _radical_inverse(i: np.ndarray) -> np.ndarray:
    bits = i.astype(np.uint32)
    bits = ((bits << 16) | (bits >> 16)) & 0xFFFFFFFF
    bits = ((bits & 0x55555555) << 1) | ((bits & 0xAAAAAAAA) >> 1)
    bits = ((bits & 0x33333333) << 2) | ((bits & 0xCCCCCCCC) >> 2)
    bits = ((bits & 0x0F0F0F0F) << 4) | ((bits & 0xF0F0F0F0) >> 4)
    bits = ((bits & 0x00FF00FF) << 8) | ((bits & 0xFF00FF00) >> 8)
    return bits.astype(np.float64) / 2.0 ** 32


def reduced_radiance(latlong: np.ndarray) -> np.ndarray:
    """(H, W, 3) RGB of a lat-long (negatives as 0), averaged down to at most MAX_CDF_WIDTH
    wide: what the directions' luminance and colours are read from."""
    rgb = np.maximum(np.asarray(latlong, np.float64)[..., :3], 0.0)
    while rgb.shape[1] > MAX_CDF_WIDTH and rgb.shape[0] >= 2:
        rgb = halve_latlong(rgb)
    return rgb


def _texel_at(image: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The lat-long's texel at unit directions d (unfiltered, as sampled)."""
    h, w = image.shape[:2]
    u, v = direction_to_latlong(d)
    col = np.clip((u * w).astype(np.int64), 0, w - 1)
    row = np.clip((v * h).astype(np.int64), 0, h - 1)
    return image[row, col]


def direction_colours(radiance: np.ndarray | None, d: np.ndarray) -> np.ndarray:
    """(count, 2): red and blue over the luminance of the reduced_radiance at directions d
    (green follows from the Rec. 709 luminance being 1), so that each weight times its colour
    estimates the RGB integral where the weight alone estimates the luminance one: the
    visible irradiance per channel. (1, 1), grey, for a constant dome and where the sky is
    black."""
    colours = np.ones((len(d), 2))
    if radiance is None:
        return colours
    rgb = _texel_at(radiance, d)
    y = rgb @ REC709_LUMA
    lit = y > 1e-30
    colours[lit] = rgb[lit][:, [0, 2]] / y[lit, None]
    return colours


def _sample_latlong(luminance: np.ndarray, count: int) -> np.ndarray:
    """(count, 3) directions distributed as luminance x solid angle (stratified)."""
    h, w = luminance.shape
    mass = luminance * texel_solid_angles(w, h)
    rows = mass.sum(axis=1)
    row_cdf = np.cumsum(rows) / rows.sum()
    i = np.arange(count)
    a, b = (i + 0.5) / count, _radical_inverse(i)
    row = np.minimum(np.searchsorted(row_cdf, a, side="right"), h - 1)
    below = np.where(row > 0, row_cdf[np.maximum(row - 1, 0)], 0.0)
    fy = (a - below) / np.maximum(row_cdf[row] - below, 1e-30)
    cols = np.cumsum(mass[row], axis=1)
    col_cdf = cols / np.maximum(cols[:, -1:], 1e-30)
    col = np.minimum((col_cdf < b[:, None]).sum(axis=1), w - 1)
    left = np.where(col > 0, col_cdf[np.arange(count), np.maximum(col - 1, 0)], 0.0)
    fx = (b - left) / np.maximum(col_cdf[np.arange(count), col] - left, 1e-30)
    u = (col + np.clip(fx, 0.0, 1.0)) / w
    v = (row + np.clip(fy, 0.0, 1.0)) / h
    return latlong_direction(u, v)


def _sampling(count: int, luminance: np.ndarray | None):
    """(directions, luminance there, density per steradian) of ``count`` directions over a
    textured dome's ``luminance`` (the balance heuristic's denominator: Σ nₖ pₖ), or None for a
    constant dome (all uniform)."""
    if count < 1:
        raise ValueError(f"the dome's occlusion needs at least 1 direction, got {count}")
    if luminance is None or float(luminance.max()) <= 0.0 or np.ptp(luminance) <= 1e-6 * luminance.max():
        return None
    uniform = max(1, round(UNIFORM_SHARE * count)) if count > 1 else count
    sampled = count - uniform
    d = np.concatenate([fibonacci_sphere(uniform), _sample_latlong(luminance, sampled)])
    value = _texel_at(luminance, d)
    # sampling texels by luminance x solid angle: a density per steradian of L / Σ L ΔΩ
    pdf_l = value / float((luminance * texel_solid_angles(luminance.shape[1], luminance.shape[0])).sum())
    return d, value, uniform / (4.0 * math.pi) + sampled * pdf_l


def dome_directions(count: int, luminance: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """(directions (count, 3), weights (count,)) in the lat-long's frame; ``luminance``: the
    dome's (H, W) luminance (of its reduced_radiance), None for a constant dome."""
    sampling = _sampling(count, luminance)
    if sampling is None:
        return fibonacci_sphere(count), np.ones(count)
    d, value, density = sampling
    weights = value / density
    return d, weights * (count / max(float(weights.sum()), 1e-30))


def direction_solid_angles(count: int, luminance: np.ndarray | None, constant: float) -> np.ndarray:
    """(count,) each of dome_directions' directions' share of the sphere in the units its
    weights are normalized to (weight = share x the sky's luminance there), also where the sky
    is black: Σ shareᵢ f(dᵢ) estimates the plain integral of f, what the radiance of an
    occluder is summed with. ``constant``: a constant dome's luminance."""
    sampling = _sampling(count, luminance)
    if sampling is None:
        return np.full(count, 1.0 / max(float(constant), 1e-30))
    _, value, density = sampling
    return (count / max(float((value / density).sum()), 1e-30)) / density
