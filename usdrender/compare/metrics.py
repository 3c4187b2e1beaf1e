"""Numbers for one pair of images: per-channel errors, PSNR, idiff-style pixel counts, FLIP.

Everything is vectorised over the whole image. Non-finite pixels (NaN, Inf in either image)
are counted, excluded from the error statistics so those stay meaningful, and counted as
failing pixels, so they can never pass silently."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from usdrender.compare.load import Image
from usdrender.compare.thresholds import Thresholds

REC709_LUMA = np.array([0.2126, 0.7152, 0.0722], np.float32)
# Below this peak luminance of the reference, FLIP's automatic HDR exposure range degenerates and
# the C++ binding calls exit() ("Start exposure must be smaller than stop exposure"): give it a
# fixed range instead.
HDR_FLIP_MIN_PEAK = 1e-5


@dataclass
class Metrics:
    channels: tuple[str, ...]
    per_channel: dict[str, dict[str, float]]
    mean_abs: float
    rms: float
    max_abs: float
    psnr: float | None  # None: the images are equal (infinite PSNR)
    pixels: int
    fail_pixels: int
    warn_pixels: int
    hardfail_pixels: int
    cluster_blocks: int  # cluster x cluster blocks whose pixels are all over fail
    nonfinite: dict[str, int]  # nan_ref, inf_ref, nan_test, inf_test (pixels)
    flip_mode: str | None = None
    flip_mean: float | None = None
    error_map: np.ndarray | None = field(default=None, repr=False)  # H x W pixel errors
    flip_map: np.ndarray | None = field(default=None, repr=False)  # H x W x 3 magma, [0, 1]

    @property
    def fail_percent(self) -> float:
        return 100.0 * self.fail_pixels / self.pixels

    @property
    def warn_percent(self) -> float:
        return 100.0 * self.warn_pixels / self.pixels

    @property
    def nonfinite_pixels(self) -> int:
        return sum(self.nonfinite.values())

    def as_dict(self) -> dict:
        return {"channels": list(self.channels), "per_channel": self.per_channel,
                "mean_abs": self.mean_abs, "rms": self.rms, "max_abs": self.max_abs,
                "psnr": self.psnr, "pixels": self.pixels, "fail_pixels": self.fail_pixels,
                "fail_percent": self.fail_percent, "warn_pixels": self.warn_pixels,
                "warn_percent": self.warn_percent, "hardfail_pixels": self.hardfail_pixels,
                "cluster_blocks": self.cluster_blocks, "nonfinite": self.nonfinite,
                "flip_mode": self.flip_mode, "flip_mean": self.flip_mean}


def flip_mode(th: Thresholds, ref: Image) -> str | None:
    mode = th.flip if th.flip != "auto" else {"display": "ldr", "colour": "hdr"}.get(ref.kind, "off")
    return None if mode == "off" or ref.rgb is None else mode


def _flip(ref: np.ndarray, test: np.ndarray, mode: str) -> tuple[np.ndarray, float]:
    import flip_evaluator as flip

    # FLIP wants finite values, [0, 1] for LDR and non-negative for HDR, C-contiguous RGB
    hi = 1.0 if mode == "ldr" else np.inf
    ref, test = (np.ascontiguousarray(np.clip(np.nan_to_num(a, nan=0.0, posinf=0.0, neginf=0.0), 0, hi),
                                      dtype=np.float32) for a in (ref, test))
    params = {}
    if mode == "hdr" and float((ref @ REC709_LUMA).max()) < HDR_FLIP_MIN_PEAK:
        params = {"startExposure": 0.0, "stopExposure": 0.0}
    fmap, mean, _ = flip.evaluate(ref, test, mode.upper(), applyMagma=True, parameters=params)
    return np.asarray(fmap, np.float32), float(mean)


def full_blocks(mask: np.ndarray, k: int) -> int:
    """How many k x k blocks (at every offset) of an H x W mask are all true: from its summed
    area table, in a few array operations."""
    h, w = mask.shape
    if h < k or w < k:
        return 0
    table = np.zeros((h + 1, w + 1), np.int64)
    table[1:, 1:] = mask.astype(np.int64).cumsum(0).cumsum(1)
    sums = table[k:, k:] - table[:-k, k:] - table[k:, :-k] + table[:-k, :-k]
    return int((sums == k * k).sum())


def compute(ref: Image, test: Image, th: Thresholds, maps: bool = True) -> Metrics:
    """ref and test must have the same size and channel names (checked by the caller). The
    pixel metrics only: FLIP is run_flip's, where they leave the verdict open."""
    channels = ref.channels
    r = ref.pixels
    t = test.take(channels)
    nonfinite = {"nan_ref": int(np.isnan(r).any(-1).sum()), "inf_ref": int(np.isinf(r).any(-1).sum()),
                 "nan_test": int(np.isnan(t).any(-1).sum()), "inf_test": int(np.isinf(t).any(-1).sum())}
    finite = np.isfinite(r).all(-1) & np.isfinite(t).all(-1)
    with np.errstate(invalid="ignore"):  # inf - inf: those pixels are counted above, not measured
        diff = np.where(finite[..., None], np.abs(t - r), 0.0).astype(np.float64)
    n = max(int(finite.sum()), 1)
    per_channel = {}
    for i, name in enumerate(channels):
        d = diff[..., i]
        per_channel[name] = {"mean_abs": float(d.sum() / n), "rms": math.sqrt(float((d * d).sum() / n)),
                             "max_abs": float(d.max())}
    mse = float((diff * diff).sum() / (n * len(channels)))
    # PSNR's peak is the largest value of either image, as in OpenImageIO's compare (1 for black)
    peak = max(float(r[finite].max()), float(t[finite].max())) if finite.any() else 0.0
    peak = peak if peak > 0 else 1.0
    scale = np.maximum(np.abs(r), 1.0) if th.relative else 1.0
    err = np.where(finite, (diff / scale).max(-1), np.inf)  # a pixel's error: its worst channel
    m = Metrics(
        channels=channels, per_channel=per_channel,
        mean_abs=float(diff.sum() / (n * len(channels))), rms=math.sqrt(mse),
        max_abs=float(diff.max()), psnr=None if mse == 0 else 10.0 * math.log10(peak * peak / mse),
        pixels=int(finite.size), fail_pixels=int((err > th.fail).sum()),
        warn_pixels=int((err > th.warn).sum()),
        hardfail_pixels=int((err > th.hardfail).sum()) if th.hardfail is not None else 0,
        cluster_blocks=full_blocks(err > th.fail, th.cluster) if th.cluster else 0,
        nonfinite=nonfinite, error_map=err.astype(np.float32) if maps else None)
    return m


def run_flip(m: Metrics, ref: Image, test: Image, mode: str, keep_map: bool) -> None:
    """FLIP of the pair (once, at the images' own resolution) into ``m``."""
    fmap, m.flip_mean = _flip(ref.take(ref.rgb), test.take(ref.rgb), mode)
    m.flip_mode = mode
    m.flip_map = fmap if keep_map else None
