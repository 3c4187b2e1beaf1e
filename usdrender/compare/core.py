"""`compare(REF, TEST)`: pair the images, measure each pair, judge it against its thresholds.

Statuses and the exit codes they map to (the run exits with the worst):
pass 0, warn 1 (2 with warn_as_error), fail 2, missing / unmatched / mismatch 3, unreadable 4."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from usdrender.compare.load import Image, UnreadableError, load
from usdrender.compare.match import find_pairs
from usdrender.compare.metrics import Metrics, compute
from usdrender.compare.thresholds import ThresholdConfig, Thresholds, load_thresholds

STATUS_EXIT = {"pass": 0, "skipped": 0, "warn": 1, "fail": 2, "missing": 3, "unmatched": 3,
               "mismatch": 3, "unreadable": 4}
STATUSES = tuple(STATUS_EXIT)


@dataclass
class Result:
    name: str
    ref: Path | None
    test: Path | None
    status: str = "pass"
    reasons: list[str] = field(default_factory=list)
    kind: str | None = None
    size: tuple[int, int] | None = None
    channels: tuple[str, ...] | None = None
    thresholds: Thresholds | None = None
    metrics: Metrics | None = None
    seconds: float = 0.0  # reading and measuring this pair (JUnit's time)
    # kept for the report: the decoded images (None when they could not be read)
    ref_image: Image | None = field(default=None, repr=False)
    test_image: Image | None = field(default=None, repr=False)

    def exit_code(self, warn_as_error: bool = False) -> int:
        return 2 if warn_as_error and self.status == "warn" else STATUS_EXIT[self.status]

    @property
    def message(self) -> str:
        return "; ".join(self.reasons) if self.reasons else "within thresholds"

    def sort_key(self) -> tuple:
        m = self.metrics
        return (-STATUS_EXIT[self.status], -(m.fail_percent if m else 0.0),
                -((m.flip_mean or 0.0) if m else 0.0), -(m.max_abs if m else 0.0), self.name)

    def as_dict(self) -> dict:
        return {"name": self.name, "ref": str(self.ref) if self.ref else None,
                "test": str(self.test) if self.test else None, "status": self.status,
                "exit_code": STATUS_EXIT[self.status], "message": self.message, "reasons": self.reasons,
                "kind": self.kind, "resolution": list(self.size) if self.size else None,
                "channels": list(self.channels) if self.channels else None,
                "thresholds": self.thresholds.model_dump() if self.thresholds else None,
                "seconds": self.seconds,
                "metrics": self.metrics.as_dict() if self.metrics else None}


@dataclass
class Summary:
    ref: Path
    test: Path
    results: list[Result]  # worst first
    config: str | None = None
    warn_as_error: bool = False

    @property
    def exit_code(self) -> int:
        return max((r.exit_code(self.warn_as_error) for r in self.results), default=0)

    @property
    def counts(self) -> dict[str, int]:
        counts = dict.fromkeys(STATUSES, 0)
        for r in self.results:
            counts[r.status] += 1
        return counts

    def as_dict(self) -> dict:
        return {"ref": str(self.ref), "test": str(self.test), "config": self.config,
                "warn_as_error": self.warn_as_error, "exit_code": self.exit_code,
                "counts": self.counts, "results": [r.as_dict() for r in self.results]}

    def line(self) -> str:
        """One line for a terminal or a CI log."""
        parts = [f"{n} {s}" for s, n in self.counts.items() if n]
        n = len(self.results)
        return f"compared {n} AOV{'s' * (n != 1)}: {', '.join(parts)} (exit {self.exit_code})"


def compare(ref: str | Path, test: str | Path, config: str | Path | ThresholdConfig | None = None,
            warn_as_error: bool = False, ignore_extra: bool = False, keep_maps: bool = False) -> Summary:
    """Compare REF against TEST (files or folders). keep_maps keeps the images and error maps a
    report needs; without it only the numbers are kept, so folders of large AOVs stay cheap."""
    cfg = config if isinstance(config, ThresholdConfig) else load_thresholds(config)
    ref, test = Path(ref), Path(test)
    results = []
    for pair in find_pairs(ref, test):
        result = Result(pair.name, pair.ref, pair.test)
        if pair.test is None:
            result.status, result.reasons = "missing", [f"not in {test} (the test)"]
        elif pair.ref is None:
            result.status = "skipped" if ignore_extra else "unmatched"
            result.reasons = [f"not in {ref} (the reference)"]
        else:
            start = time.perf_counter()
            _measure(result, cfg, keep_maps)
            result.seconds = time.perf_counter() - start
        results.append(result)
    results.sort(key=Result.sort_key)
    return Summary(ref, test, results, cfg.source, warn_as_error)


def _measure(result: Result, cfg: ThresholdConfig, keep_maps: bool) -> None:
    try:
        a = load(result.ref)
        b = load(result.test)
    except UnreadableError as exc:
        result.status, result.reasons = "unreadable", [str(exc)]
        return
    result.kind, result.size, result.channels = a.kind, a.size, a.channels
    if keep_maps:
        result.ref_image, result.test_image = a, b
    if a.size != b.size:
        result.status = "mismatch"
        result.reasons = [f"resolution {a.size[0]}x{a.size[1]} in the reference, "
                          f"{b.size[0]}x{b.size[1]} in the test"]
        return
    lacks = [c for c in a.channels if c not in b.channels]
    extra = [c for c in b.channels if c not in a.channels]
    if lacks or extra:
        result.status = "mismatch"
        result.reasons = [text for text in (
            f"the test lacks channel{'s' * (len(lacks) > 1)} {', '.join(lacks)}" if lacks else "",
            f"the test has extra channel{'s' * (len(extra) > 1)} {', '.join(extra)}" if extra else "")
            if text]
        return
    th = cfg.for_aov(result.name, a.kind)
    result.thresholds = th
    m = result.metrics = compute(a, b, th, maps=keep_maps)
    result.status, result.reasons = judge(m, th)
    if th.flip in ("ldr", "hdr") and m.flip_mode is None:  # asked for, but there is no R, G, B
        result.reasons.append(f"flip: {th.flip} ignored, the image has no R, G, B channels")


def judge(m: Metrics, th: Thresholds) -> tuple[str, list[str]]:
    fails, warns = [], []
    nf = m.nonfinite
    if m.nonfinite_pixels:
        fails.append(f"non-finite pixels: reference {nf['nan_ref']} NaN, {nf['inf_ref']} Inf; "
                     f"test {nf['nan_test']} NaN, {nf['inf_test']} Inf")
    if m.fail_percent > th.failpercent:
        fails.append(f"{m.fail_percent:.3g}% of pixels over fail {th.fail:g} "
                     f"(failpercent {th.failpercent:g})")
    if m.hardfail_pixels:
        fails.append(f"{m.hardfail_pixels} pixels over hardfail {th.hardfail:g}")
    if m.cluster_blocks:
        fails.append(f"an area over fail {th.fail:g} ({m.cluster_blocks} blocks of {th.cluster} x "
                     f"{th.cluster} failing pixels)")
    for key, value in (("max_abs", m.max_abs), ("mean_abs", m.mean_abs), ("rms", m.rms),
                       ("flip_mean", m.flip_mean)):
        bound = getattr(th, key)
        if bound is not None and value is not None and value > bound:
            fails.append(f"{key} {value:.4g} > {bound:g}")
    if th.psnr is not None and m.psnr is not None and m.psnr < th.psnr:
        fails.append(f"psnr {m.psnr:.2f} dB < {th.psnr:g} dB")
    if fails:
        return "fail", fails
    if m.warn_percent > th.warnpercent:
        warns.append(f"{m.warn_percent:.3g}% of pixels over warn {th.warn:g} "
                     f"(warnpercent {th.warnpercent:g})")
    if th.flip_warn is not None and m.flip_mean is not None and m.flip_mean > th.flip_warn:
        warns.append(f"flip_mean {m.flip_mean:.4g} > flip_warn {th.flip_warn:g}")
    return ("warn", warns) if warns else ("pass", [])
