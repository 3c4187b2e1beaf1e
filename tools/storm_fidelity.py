"""Fidelity against Hydra Storm on public stages: each stage is framed by the same camera
(shared/tools/frame_stage.py), rendered by Storm (shared/tools/storm_ref.py, in a venv with the
`bpy` wheel) and by usdrender, each image normalised by its 99th-percentile luminance and
compared with FLIP (LDR). Prints the table of docs/fidelity.md and writes side-by-side PNGs.

Not needed by the tests or CI. Storm references are cached in OUT/<stage>/storm.png.

    python tools/storm_fidelity.py OUT [--storm-python /work/storm/bin/python]
        [--renderer NAME=PYTHON]... [--width 512] [--storm-timeout 900] [--only TEXT]
        [--complexity auto|low|medium|high|veryhigh]

``--renderer`` adds another usdrender to compare side by side, the one installed for that
Python interpreter (e.g. the code before a change, ``git archive``d and pip-installed into
its own venv); the checkout this script belongs to, run with this interpreter, is ``ours``.

usdrender shades with Storm's specular lobe (``--set forward.specular=storm``, the same for the
transparent pass: Storm's epsilon in GGX D and in 4 n.l n.v) unless ``--specular`` says
otherwise; ``--specular none`` passes no such setting, for a usdrender from before it existed.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("USDRENDER_SHARED_ASSETS", REPO.parent / "shared" / "assets")).resolve()
TOOLS = SHARED.parent / "tools"
LUMA = np.array([0.2126, 0.7152, 0.0722])
AMBIENT = "[0.02, 0.02, 0.02]"


def preview_surface_stages() -> list[Path]:
    return sorted((SHARED / "openusd" / "testUsdImagingGLPreviewSurface").glob("*.usda"))


def held_out_stages() -> list[Path]:
    wg = SHARED / "usd-wg"
    return (sorted((wg / "schemaTests").rglob("*.usda"))
            + [wg / "Teapot" / "Teapot.usd", wg / "TextureTransformTest" / "TextureTransformTest.usd"]
            + sorted((wg / "TextureCoordinateTest").glob("*.usda"))
            + sorted((wg / "MaterialXTest").glob("*.usda"))
            + [wg / "OpenChessSet" / "chess_set.usda",
               wg / "StandardShaderBall" / "standard_shader_ball_scene.usda"])


def own_camera_stages() -> list[tuple[Path, str]]:
    """Stages also compared through a camera of their own, as their author framed them: the
    framing camera sees the StandardShaderBall's walls from outside."""
    ball = SHARED / "usd-wg" / "StandardShaderBall" / "standard_shader_ball_scene.usda"
    return [(ball, "/standard_shader_ball_scene/camera")]


def animated_stages() -> list[tuple[Path, float]]:
    """Stages that move, each at the times it is compared at (a skinned character)."""
    elephant = SHARED / "usd-wg" / "ElephantWithMonochord" / "SoC-ElephantWithMonochord.usdc"
    return [(elephant, 600.0), (elephant, 1500.0)]


def stage_id(stage: Path) -> str:
    return str(stage.relative_to(SHARED)).replace("/", "__").rsplit(".", 1)[0]


def run(cmd: list[str], timeout: float, env: dict | None = None, cwd: Path | None = None
        ) -> tuple[int, str, float]:
    start = time.perf_counter()
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env, cwd=cwd)
        return done.returncode, (done.stderr or "")[-2000:], time.perf_counter() - start
    except subprocess.TimeoutExpired:
        return 124, f"timed out after {timeout:.0f} s", time.perf_counter() - start


def load_rgb(path: Path) -> np.ndarray:
    """RGB in [0, 1], composited over black where the file has alpha."""
    px = np.asarray(oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT), dtype=np.float64)
    if px.shape[2] == 4:
        return px[..., :3] * px[..., 3:4]
    return px[..., :3] if px.shape[2] >= 3 else np.repeat(px[..., :1], 3, axis=2)


def normalised(rgb: np.ndarray) -> np.ndarray:
    """Divided by the 99th percentile of the luminance of the lit pixels, clipped to [0, 1]:
    exposures, light units and tone curves differ between the renderers, shapes and materials
    should not."""
    lum = rgb @ LUMA
    lit = lum[lum > 1.0 / 255.0]
    scale = np.percentile(lit, 99) if lit.size else 1.0
    return np.clip(rgb / max(scale, 1e-6), 0.0, 1.0)


def flip_mean(ref: np.ndarray, test: np.ndarray) -> tuple[float, np.ndarray]:
    import flip_evaluator as flip

    fmap, mean, _ = flip.evaluate(np.ascontiguousarray(ref, np.float32),
                                  np.ascontiguousarray(test, np.float32), "LDR")
    return float(mean), np.asarray(fmap, np.float32)


# storm_ref.py's --complexity as usdrender's (usdrecord's names): the same refinement level
COMPLEXITY_NAMES = {"1.0": "low", "1.1": "medium", "1.2": "high", "1.3": "veryhigh"}


def render_ours(wrapper: Path, out: Path, width: int, python: str | None, timeout: float,
                complexity: str = "low", at: float | None = None, specular: str = "storm",
                camera: str = "/FrameCam"):
    """usdrender through the stage's FrameCam with a camera light, as storm_ref.py renders,
    refining subdivision surfaces as far as Storm did, shading with the ``specular`` lobe
    given (Storm's by default)."""
    env = dict(os.environ)
    if python is None:  # this checkout
        env["PYTHONPATH"] = str(REPO)
    # the neutral pipeline: forward, no effects, no tone curve, and the small ambient of Storm's
    # camera light (usdAppUtils' frame recorder: 0.01 scene ambient on the 0.2 material
    # ambient); a usdrender from before it existed gets the same by --set
    look = ["-p", "neutral"] if python is None else [
        "-p", "forward", "--set", "tonemap.operator=none", "--set", "colour.view=Un-tone-mapped",
        "--set", f"forward.ambient={AMBIENT}", "--set", f"transparent.ambient={AMBIENT}"]
    cmd = [python or sys.executable, "-m", "usdrender", "render", str(wrapper), "-o", str(out),
           "--camera", camera, "--res", f"{width}x{width}", "--headlight", *look,
           # Storm draws no background for a dome without a texture (the one such stage here)
           "--set", "forward.dome_background=false"]
    if specular != "none":
        cmd += ["--set", f"forward.specular={specular}", "--set", f"transparent.specular={specular}"]
    if complexity != "low":  # usdrender from before --complexity existed only draws cages
        cmd += ["--complexity", complexity]
    if at is not None:
        cmd += ["--time", str(at)]
    # run away from any checkout: python -m puts the working folder first on sys.path
    return run(cmd, timeout, env, cwd=out.parent)


def side_by_side(images: list[np.ndarray], path: Path) -> None:
    h = max(i.shape[0] for i in images)
    row = np.concatenate([np.pad(i, ((0, h - i.shape[0]), (0, 4), (0, 0))) for i in images], axis=1)
    buf = oiio.ImageBuf(oiio.ImageSpec(row.shape[1], row.shape[0], 3, "uint8"))
    buf.set_pixels(oiio.ROI(), np.ascontiguousarray(row, np.float32))
    buf.write(str(path))


def evaluate(stage: Path, out: Path, args, renderers: dict[str, str | None],
             at: float | None = None, camera: str | None = None) -> dict:
    """``at``: the time code both render (None: the stage's start, as usdrecord); ``camera``:
    one of the stage's own (None: the framing camera of a wrapper stage)."""
    suffix = ("" if at is None else f"@{at:g}") + ("" if camera is None else f"@{camera}")
    folder = out / (stage_id(stage) + suffix.replace("/", "_"))
    folder.mkdir(parents=True, exist_ok=True)
    wrapper = folder / "wrap.usda" if camera is None else stage
    camera = camera or "/FrameCam"
    record: dict = {"stage": str(stage.relative_to(SHARED)) + suffix}
    timed = [] if at is None else ["--time", str(at)]
    if not wrapper.exists():
        code, err, _ = run([sys.executable, str(TOOLS / "frame_stage.py"), str(stage), str(wrapper)], 300)
        if code != 0:
            record["error"] = f"frame_stage: {err.strip().splitlines()[-1] if err.strip() else code}"
            return record
    storm = folder / "storm.png"
    storm_meta = folder / "storm.json"  # the complexity Storm rendered the cached image at
    # storm_ref.py's "very high" complexity (smooth implicit shapes, refined subdivision
    # surfaces); where that takes too long on llvmpipe, "low" (the cages, as usdrender draws them)
    code = None
    for complexity in args.storm_complexity.split(","):
        if storm.exists() or args.cached_only:
            break
        code, err, secs = run([args.storm_python, str(TOOLS / "storm_ref.py"), str(wrapper), str(storm),
                               "--width", str(args.width), "--camera", camera, "--complexity",
                               complexity] + timed, args.storm_timeout)
        record["storm_s"] = round(secs, 1)
        if storm.exists():
            storm_meta.write_text(json.dumps({"complexity": complexity, "seconds": round(secs, 1)}))
        if code != 124:
            break
    if not storm.exists():
        record["storm"] = {None: "not cached", 124: "timed out"}.get(code, "failed")
        return record
    storm_complexity = json.loads(storm_meta.read_text())["complexity"] if storm_meta.exists() \
        else args.storm_complexity.split(",")[0]
    record["storm_complexity"] = storm_complexity
    ref = normalised(load_rgb(storm))
    images = [ref]
    for name, python in renderers.items():
        dest = folder / name
        code, err, secs = render_ours(wrapper, dest, args.width, python, args.timeout,
                                      COMPLEXITY_NAMES.get(storm_complexity, "low")
                                      if args.complexity == "auto" else args.complexity, at,
                                      args.specular, camera)
        record[f"{name}_s"] = round(secs, 1)
        png = dest / "beauty.png"
        if code != 0 or not png.exists():
            record[name] = None
            record[f"{name}_error"] = err.strip().splitlines()[-1] if err.strip() else f"exit {code}"
            images.append(np.zeros_like(ref))
            continue
        test = normalised(load_rgb(png))
        if test.shape != ref.shape:
            record[name] = None
            record[f"{name}_error"] = f"size {test.shape[:2]} against Storm's {ref.shape[:2]}"
            continue
        record[name], fmap = flip_mean(ref, test)
        images += [test, fmap]
    side_by_side(images, folder / "side_by_side.png")
    return record


def summary(records: list[dict], names: list[str], preview: set[str]) -> str:
    lines = ["| what | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]

    def values(name, in_preview):
        return [r[name] for r in records if (r["stage"] in preview) == in_preview
                and r.get(name) is not None]

    def fails(name, in_preview):
        return sum(1 for r in records if (r["stage"] in preview) == in_preview and name in r
                   and r[name] is None)

    for label, in_preview, fn in (("median FLIP, UsdPreviewSurface test stages", True, np.median),
                                  ("worst FLIP, UsdPreviewSurface test stages", True, np.max),
                                  ("median FLIP, held-out public stages", False, np.median)):
        cells = []
        for n in names:
            v = values(n, in_preview)
            cells.append(f"{fn(v):.3f} ({len(v)} stages)" if v else "–")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines.append("| held-out stages that fail to render | "
                 + " | ".join(str(fails(n, False)) for n in names) + " |")
    no_ref = [r["stage"] for r in records if "storm" in r]
    lines.append(f"\nNo Storm reference (not counted): {', '.join(no_ref) or 'none'}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", type=Path)
    ap.add_argument("--storm-python", default="/work/storm/bin/python")
    ap.add_argument("--renderer", action="append", default=[],
                    help="NAME=PYTHON: the usdrender of another interpreter to compare (repeatable)")
    ap.add_argument("--width", type=int, default=512)
    ap.add_argument("--storm-timeout", type=float, default=900)
    ap.add_argument("--timeout", type=float, default=900, help="per usdrender render")
    ap.add_argument("--only", default="", help="only stages whose path contains this")
    ap.add_argument("--storm-complexity", default="1.3,1.0",
                    help="storm_ref.py complexities to try in turn while Storm times out")
    ap.add_argument("--cached-only", action="store_true",
                    help="skip stages without a cached Storm image instead of rendering one")
    ap.add_argument("--complexity", default="auto",
                    help="usdrender's --complexity; auto: the level Storm's reference used")
    ap.add_argument("--specular", default="storm", choices=("storm", "spec", "none"),
                    help="the specular lobe usdrender shades with (none: leave it unset)")
    args = ap.parse_args()
    renderers: dict[str, str | None] = {"ours": None}
    for item in args.renderer:
        name, _, path = item.partition("=")
        renderers[name] = path
    preview = {str(s.relative_to(SHARED)) for s in preview_surface_stages()}
    stages = ([(s, None, None) for s in preview_surface_stages() + held_out_stages()]
              + [(s, at, None) for s, at in animated_stages()]
              + [(s, None, camera) for s, camera in own_camera_stages()])
    stages = [entry for entry in stages if args.only in str(entry[0])]
    args.out.mkdir(parents=True, exist_ok=True)
    records = []
    for stage, at, camera in stages:
        record = evaluate(stage, args.out, args, renderers, at, camera)
        records.append(record)
        cells = "  ".join(f"{n} {record[n]:.3f}" if record.get(n) is not None else
                          f"{n} {record.get(n + '_error', record.get('storm', '-'))}" for n in renderers)
        print(f"{record['stage']}: {cells}", flush=True)
        (args.out / "records.json").write_text(json.dumps(records, indent=1))
    print()
    print(summary(records, list(renderers), preview))


if __name__ == "__main__":
    main()
