"""Fidelity against a path tracer: usdrender, Hydra Storm and Blender Cycles on eight small lit
stages (tools/cycles_scenes/, written by tools/make_cycles_scenes.py), compared with FLIP.

    python tools/cycles_fidelity.py OUT [--bpy-python /work/.storm/bin/python] [--width 128]
        [--spp-direct 512] [--spp-bounces 1024] [--only NAME] [--noise-floor all|direct|none]
        [--set PASS.KEY=VALUE]...

One command, run from any folder with this checkout's usdrender importable (PYTHONPATH). For each
stage, through its camera /World/cam at WIDTH x WIDTH:

- *direct*: usdrender's direct light (``-p deferred_basic`` with ``lighting.dome_occlusion`` on
  and no tone curve: no SSAO, SSR, bloom or indirect light) against Cycles ``--bounces 0``;
- *4 bounces*: usdrender's default pipeline (``beauty.exr``: everything but the tone curve)
  against Cycles ``--bounces 4``;
- Storm (``storm_ref.py --no-camera-light``, the stage's lights only, linear) against both.

Every image is a linear Rec.709 EXR, composited over black (Cycles' film is transparent, and
usdrender draws no dome behind empty pixels here), then put through one fixed display transform,
the sRGB view without a tone curve (clip to [0, 1], the sRGB encoding: Blender's "Standard",
OCIO's "Un-tone-mapped"), and compared with FLIP's LDR mean (``flip-evaluator``), the reference
being Cycles. The noise floor is FLIP between Cycles with seed 0 and seed 1 at the same spp:
the figures mean something only well above it. ``--noise-floor`` chooses which comparisons
render that second seed (all by default; a second seed already cached is always used).

Cold, on two shared CPU cores, the references take about an hour and a half with the noise floor
(a 4-bounce Cycles render 2.5-5 minutes at 128 px and 1024 spp, a direct one 1-4 minutes, Storm
seconds); the indirect-light part of Cycles' noise needs more samples than that to resolve
issue 22's 4-bounce targets (docs/fidelity.md), so give ``--spp-bounces 4096`` once they are near.

The references are cached in OUT/cache/, named by a hash of the stage's bytes, every file it
depends on (its textures), the reference script's bytes and its options; re-running after a
change to usdrender re-renders only usdrender (seconds a stage). The stages' own lights and
materials are all that is compared: shared/tools/cycles_ref.py re-derives each UsdLux light for
Cycles and rebuilds each UsdPreviewSurface as Storm's model (its docstring says how).

Writes OUT/results.json (the FLIP figures, deterministic for the same inputs), OUT/results.md
(the table of docs/fidelity.md), OUT/timings.json, and per stage OUT/NAME/side_by_side.png:
top row direct light, bottom row 4 bounces; in each, Cycles | usdrender | FLIP map | Storm |
FLIP map. ``--set`` passes extra settings to both usdrender renders (to try a change).
Exit 0 when every figure was measured, 1 when a render failed, 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
from storm_fidelity import run  # this folder is on sys.path when a script of it runs

REPO = Path(__file__).resolve().parents[1]
SCENES = REPO / "tools" / "cycles_scenes"
SHARED_TOOLS = Path(os.environ.get("USDRENDER_SHARED_ASSETS", REPO.parent / "shared" / "assets")
                    ).resolve().parent / "tools"
ORDER = ("room_corner", "softbox", "disk_spot", "dome", "cylinder", "sphere_light", "distant", "door")
TARGETS = {"direct": (0.012, 0.04), "bounces4": (0.04, 0.08)}  # issue 22: (median, every stage)
# the two comparisons: usdrender's settings and the Cycles bounces each is measured against
MODES = {
    "direct": {"bounces": 0, "usdrender": ["-p", "deferred_basic", "--set", "tonemap.operator=none",
                                           "--set", "lighting.dome_occlusion.enable=true"]},
    "bounces4": {"bounces": 4, "usdrender": ["-p", "default"]},
}
EMPTY_IS_BLACK = ["--set", "lighting.dome_background=false"]


def display(linear: np.ndarray) -> np.ndarray:
    """The one display transform every image goes through before FLIP: clipped to [0, 1] and
    sRGB-encoded (the piecewise sRGB curve), float32 RGB."""
    c = np.clip(linear, 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055).astype(np.float32)


def flip_mean(reference: np.ndarray, test: np.ndarray) -> tuple[float, np.ndarray]:
    """FLIP's LDR mean of two linear RGB images through display(), and its error map coloured
    for the side-by-side picture (magma): per-pixel values need ``applyMagma=False``."""
    import flip_evaluator as flip

    fmap, mean, _ = flip.evaluate(np.ascontiguousarray(display(reference)),
                                  np.ascontiguousarray(display(test)), "LDR")
    return float(mean), np.asarray(fmap, np.float32)


def load_linear(path: Path) -> np.ndarray:
    """The RGB channels of an EXR as written: over black (Cycles' transparent film and
    usdrender premultiply by coverage; Storm's alpha is 1 everywhere, its clear colour black)."""
    buf = oiio.ImageBuf(str(path))
    px = np.asarray(buf.get_pixels(oiio.FLOAT), dtype=np.float64)
    if buf.has_error or px.ndim != 3:
        raise OSError(f"{path}: {buf.geterror() or 'not an image'}")
    names = list(buf.spec().channelnames)
    return np.stack([px[..., names.index(c)] for c in "RGB"], axis=-1)


def dependencies(stage: Path) -> list[Path]:
    """The stage's file and every layer and asset it resolves (its textures), sorted."""
    from pxr import UsdUtils

    layers, assets, _ = UsdUtils.ComputeAllDependencies(str(stage))
    files = {Path(layer.realPath) for layer in layers if layer.realPath} | {Path(a) for a in assets}
    return sorted(files)


def cache_key(renderer: str, script: Path, stage: Path, options: dict) -> str:
    digest = hashlib.sha256()
    digest.update(json.dumps([renderer, options], sort_keys=True).encode())
    for path in [script, *dependencies(stage)]:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:20]


def last_line(err: str, code: int) -> str:
    lines = [line for line in err.strip().splitlines() if line.strip()]
    return lines[-1] if lines else f"exit {code}"


class References:
    """Cycles and Storm renders, cached by what they depend on."""

    def __init__(self, out: Path, args, timings: dict):
        self.cache = out / "cache"
        self.cache.mkdir(parents=True, exist_ok=True)
        self.args = args
        self.timings = timings

    def cycles(self, stage: Path, bounces: int, seed: int, render: bool = True) -> Path | None:
        """The cached render (made first unless ``render`` is false: then None if not cached)."""
        spp = self.args.spp_direct if bounces == 0 else self.args.spp_bounces
        options = {"width": self.args.width, "spp": spp, "bounces": bounces, "seed": seed,
                   "camera": "/World/cam"}
        script = SHARED_TOOLS / "cycles_ref.py"
        return self._render("cycles", script, stage, options, [
            "--width", str(self.args.width), "--spp", str(spp), "--camera", "/World/cam",
            "--bounces", str(bounces), "--seed", str(seed)], render)

    def storm(self, stage: Path) -> Path:
        options = {"width": self.args.width, "camera": "/World/cam", "camera_light": False,
                   "color": "disabled", "complexity": 1.3}
        script = SHARED_TOOLS / "storm_ref.py"
        return self._render("storm", script, stage, options, [
            "--width", str(self.args.width), "--camera", "/World/cam", "--no-camera-light",
            "--color", "disabled", "--complexity", "1.3"])

    def _render(self, renderer: str, script: Path, stage: Path, options: dict, flags: list[str],
                render: bool = True) -> Path | None:
        out = self.cache / f"{stage.stem}-{renderer}-{cache_key(renderer, script, stage, options)}.exr"
        if out.exists() or not render:
            return out if out.exists() else None
        tmp = out.with_suffix(".partial.exr")
        code, err, secs = run([self.args.bpy_python, str(script), str(stage), str(tmp), *flags],
                              self.args.timeout, cwd=self.cache)
        self.timings[out.name] = round(secs, 1)
        if code != 0 or not tmp.exists():
            raise RuntimeError(f"{renderer} on {stage.name}: {last_line(err, code)}")
        tmp.rename(out)
        print(f"  {out.name}: {secs:.0f} s", flush=True)
        return out


def render_usdrender(stage: Path, dest: Path, mode: str, args, timings: dict) -> Path:
    """This checkout's usdrender through the stage's camera; its linear beauty.exr."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])]))
    extra = [flag for item in args.set for flag in ("--set", item)]
    cmd = [sys.executable, "-m", "usdrender", "render", str(stage), "-o", str(dest),
           "--camera", "/World/cam", "--res", f"{args.width}x{args.width}",
           *MODES[mode]["usdrender"], *EMPTY_IS_BLACK, *extra]
    # away from the checkout: python -m puts the working folder first on sys.path
    code, err, secs = run(cmd, args.timeout, env, cwd=dest.parent)
    timings[f"{stage.stem}-usdrender-{mode}"] = round(secs, 1)
    beauty = dest / "beauty.exr"
    if code != 0 or not beauty.exists():
        raise RuntimeError(f"usdrender ({mode}) on {stage.name}: {last_line(err, code)}")
    return beauty


def side_by_side(rows: list[list[np.ndarray]], path: Path) -> None:
    """Rows of display-referred RGB images (FLIP maps as they come), 4 pixels apart."""
    lines = [np.concatenate([np.pad(i, ((0, 4), (0, 4), (0, 0))) for i in row], axis=1) for row in rows]
    sheet = np.ascontiguousarray(np.concatenate(lines, axis=0), np.float32)
    buf = oiio.ImageBuf(oiio.ImageSpec(sheet.shape[1], sheet.shape[0], 3, "uint8"))
    buf.set_pixels(oiio.ROI(), sheet)
    buf.write(str(path))


def evaluate(stage: Path, out: Path, refs: References, args, timings: dict) -> dict:
    folder = out / stage.stem
    folder.mkdir(parents=True, exist_ok=True)
    record: dict = {"stage": stage.stem}
    storm = load_linear(refs.storm(stage))
    rows = []
    for mode, spec in MODES.items():
        cycles = load_linear(refs.cycles(stage, spec["bounces"], 0))
        ours = load_linear(render_usdrender(stage, folder / mode, mode, args, timings))
        record[f"{mode}_usdrender"], ours_map = flip_mean(cycles, ours)
        record[f"{mode}_storm"], storm_map = flip_mean(cycles, storm)
        # the second seed where asked for, or where it is cached anyway
        other_seed = refs.cycles(stage, spec["bounces"], 1, render=args.noise_floor in ("all", mode))
        if other_seed is not None:
            record[f"{mode}_noise"] = flip_mean(cycles, load_linear(other_seed))[0]
        rows.append([display(cycles), display(ours), ours_map, display(storm), storm_map])
    side_by_side(rows, folder / "side_by_side.png")
    return {k: round(v, 4) if isinstance(v, float) else v for k, v in record.items()}


def summary(records: list[dict]) -> dict:
    """Median and worst per column, and the issue's targets met or not."""
    result: dict = {}
    for mode, (median_target, worst_target) in TARGETS.items():
        for who in ("usdrender", "storm", "noise"):
            values = [r[f"{mode}_{who}"] for r in records if f"{mode}_{who}" in r]
            if values:
                result[f"{mode}_{who}_median"] = round(float(np.median(values)), 4)
                result[f"{mode}_{who}_worst"] = round(float(np.max(values)), 4)
        if f"{mode}_usdrender_median" in result:
            result[f"{mode}_targets_met"] = bool(
                result[f"{mode}_usdrender_median"] <= median_target
                and result[f"{mode}_usdrender_worst"] <= worst_target)
        result[f"{mode}_closer_than_storm"] = [r["stage"] for r in records
                                               if r[f"{mode}_usdrender"] < r[f"{mode}_storm"]]
    return result


def table(records: list[dict], totals: dict, args) -> str:
    """The markdown table: one row per stage, then the medians and the worst."""
    cols = [(f"{m}_{w}", f"{label}: {name}") for m, label in (("direct", "direct"), ("bounces4", "4 bounces"))
            for w, name in (("usdrender", "usdrender"), ("storm", "Storm"), ("noise", "noise"))]
    cols = [c for c in cols if any(c[0] in r for r in records)]
    lines = ["| stage | " + " | ".join(name for _, name in cols) + " |", "|---|" + "---|" * len(cols)]
    def cell(key: str, value: float) -> str:  # the noise floor is far smaller: one more digit
        return f"{value:.4f}" if key.endswith("_noise") else f"{value:.3f}"

    for r in records:
        lines.append(f"| {r['stage']} | " + " | ".join(cell(key, r[key]) if key in r else "–"
                                                          for key, _ in cols) + " |")
    for what in ("median", "worst"):
        cells = " | ".join(f"**{cell(key, totals[f'{key}_{what}'])}**" for key, _ in cols)
        lines.append(f"| **{what}** | {cells} |")
    lines.append("")
    lines.append(f"FLIP (LDR mean) against Cycles, {args.width} x {args.width} pixels, Cycles at "
                 f"{args.spp_direct} spp (direct) and {args.spp_bounces} spp (4 bounces); noise: "
                 "Cycles seed 0 against seed 1 at the same spp (–: not rendered, `--noise-floor`). "
                 "Targets (issue 22): direct median <= 0.012, every "
                 "stage <= 0.04; 4 bounces median <= 0.04, every stage <= 0.08.")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", type=Path)
    ap.add_argument("--bpy-python", default="/work/.storm/bin/python",
                    help="a Python with the bpy wheel (Cycles and Storm)")
    ap.add_argument("--width", type=int, default=128)
    ap.add_argument("--spp-direct", type=int, default=512, help="Cycles samples, --bounces 0")
    ap.add_argument("--spp-bounces", type=int, default=1024, help="Cycles samples, --bounces 4")
    ap.add_argument("--only", default="", help="only the stages whose name contains this")
    ap.add_argument("--noise-floor", choices=("all", "direct", "none"), default="all",
                    help="which comparisons render Cycles' second seed (one cached is always used)")
    ap.add_argument("--set", action="append", default=[], metavar="PASS.KEY=VALUE",
                    help="passed to both usdrender renders")
    ap.add_argument("--timeout", type=float, default=3600, help="seconds per render")
    args = ap.parse_args()
    stages = [SCENES / f"{name}.usda" for name in ORDER if args.only in name]
    if not stages:
        print(f"cycles_fidelity: no stage in {SCENES} matches --only {args.only!r}", file=sys.stderr)
        return 2
    if not Path(args.bpy_python).exists():
        print(f"cycles_fidelity: --bpy-python {args.bpy_python} not found (a venv with bpy)", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    timings: dict = {}
    refs = References(args.out, args, timings)
    records, failed = [], []
    for stage in stages:
        print(f"{stage.stem}:", flush=True)
        try:
            record = evaluate(stage, args.out, refs, args, timings)
        except (RuntimeError, OSError) as exc:
            print(f"  failed: {exc}", flush=True)
            failed.append(f"{stage.stem}: {exc}")
            continue
        records.append(record)
        print("  " + "  ".join(f"{k} {v:.4f}" for k, v in record.items() if k != "stage"), flush=True)
        (args.out / "timings.json").write_text(json.dumps(timings, indent=1, sort_keys=True))
    if not records:
        return 1
    totals = summary(records)
    (args.out / "results.json").write_text(json.dumps(
        {"width": args.width, "spp_direct": args.spp_direct, "spp_bounces": args.spp_bounces,
         "stages": records, "summary": totals, "failed": failed}, indent=1, sort_keys=True) + "\n")
    text = table(records, totals, args)
    (args.out / "results.md").write_text(text + "\n")
    print()
    print(text)
    for mode in TARGETS:
        print(f"{mode}: targets {'met' if totals.get(f'{mode}_targets_met') else 'NOT met'}; closer than "
              f"Storm on {len(totals[f'{mode}_closer_than_storm'])} of {len(records)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
