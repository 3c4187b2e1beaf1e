"""Golden AOVs: what each golden scene renders, and `make goldens`, which re-renders them and
writes a review report comparing the previous goldens with the new ones.

Run only through `make goldens` (python tests/goldens.py), after a change that is meant to
move pixels; then review the report before committing tests/golden/."""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
GOLDEN = REPO / "tests" / "golden"
PIPELINE = GOLDEN / "pipeline.yaml"
THRESHOLDS = GOLDEN / "thresholds.yaml"
REVIEW = REPO / "out" / "goldens-review"


@dataclass
class GoldenScene:
    name: str
    stage: Path
    resolution: str
    files: tuple[str, ...]  # what is kept as golden; the render writes more
    overrides: list[str] = field(default_factory=list)

    @property
    def folder(self) -> Path:
        return GOLDEN / self.name


SCENES = [
    GoldenScene("default", REPO / "scenes" / "default.usda", "96x54",
                ("beauty.png", "beauty.exr", "depth.exr", "normal.exr", "albedo.exr", "material.exr",
                 "position.exr")),
    GoldenScene("materials", GOLDEN / "scenes" / "materials.usda", "96x48",
                ("beauty.png", "beauty.exr"), ["aovs=[]"]),
    GoldenScene("zup_ortho", GOLDEN / "scenes" / "zup_ortho.usda", "64x48",
                ("beauty.png", "depth.exr", "normal.exr"), ["aovs=[depth, normal]"]),
]


def render_scene(scene: GoldenScene, outdir: Path) -> Path:
    """Render a golden scene exactly as its goldens were made. Paths are given relative to the
    repository (the EXRs record the stage path), so run this from the repository root."""
    from usdrender.render import RenderRequest, render

    stage, pipeline = (str(p.relative_to(REPO)) for p in (scene.stage, PIPELINE))
    render(RenderRequest(stage=stage, pipeline=pipeline, outdir=str(outdir),
                         resolution=scene.resolution, overrides=list(scene.overrides)))
    return outdir


def same_pixels(a: Path, b: Path) -> bool:
    from usdrender.compare.load import UnreadableError, load

    try:
        x, y = load(a), load(b)
    except UnreadableError:
        return False
    return x.channels == y.channels and x.pixels.shape == y.pixels.shape and \
        np.array_equal(x.pixels, y.pixels, equal_nan=True)


def _shown(path: Path) -> str:
    return str(path.relative_to(REPO)) if path.is_relative_to(REPO) else str(path)


def _change(result) -> str:
    """What changed in one rewritten golden, from the review comparison."""
    m = result.metrics
    if m is None:
        return result.message
    return (f"pixels changed: max {m.max_abs:.3g}, {m.fail_percent:.2g}% over fail; "
            f"compare says {result.status}")


def main(argv: list[str] | None = None) -> int:
    """Re-render every golden scene; name each file rewritten and why. Exit 1 when any golden
    changed (review the reports, then commit), unless --accept; 4 when one cannot be read."""
    import argparse

    from usdrender.compare import compare
    from usdrender.compare.report import colour_of, write_report

    args = argparse.ArgumentParser(prog="make goldens", description=main.__doc__)
    args.add_argument("--accept", action="store_true",
                      help="exit 0 even when goldens changed (make goldens ACCEPT=1)")
    accept = args.parse_args(argv).accept
    worst, rewritten = 0, []
    with tempfile.TemporaryDirectory(prefix="usdrender-goldens-") as tmp:
        for scene in SCENES:
            fresh = render_scene(scene, Path(tmp) / scene.name)
            old = Path(tmp) / f"{scene.name}.old"
            if scene.folder.is_dir():
                shutil.copytree(scene.folder, old)
                shutil.rmtree(scene.folder)
            scene.folder.mkdir(parents=True)
            changed = []
            for name in scene.files:
                # an image whose pixels did not change keeps its old bytes (goldens made
                # before files were reproducible carry a DateTime), so git shows only real changes
                unchanged = (old / name).is_file() and same_pixels(old / name, fresh / name)
                shutil.copy2(old / name if unchanged else fresh / name, scene.folder / name)
                if not unchanged:
                    changed.append(name)
            removed = sorted(p.name for p in old.iterdir() if p.name not in scene.files) \
                if old.is_dir() else []
            if old.is_dir():
                # reference = the previous goldens, test = the new ones, shown like the render
                summary = compare(old, scene.folder, THRESHOLDS, keep_maps=True)
                page = write_report(summary, REVIEW / scene.name, colour_of(fresh))
                worst = max(worst, summary.exit_code if summary.exit_code >= 4 else 0)
                results = {r.name: r for r in summary.results}
                print(f"{scene.name}: {len(changed)} of {len(scene.files)} file(s) changed; "
                      f"review {page}")
            else:
                results = {}
                print(f"{scene.name}: new goldens in {scene.folder}")
            for name in changed:
                why = _change(results[name]) if name in results else "new"
                print(f"  rewrote {_shown(scene.folder / name)} ({why})")
                rewritten.append(scene.folder / name)
            for name in removed:
                print(f"  removed {_shown(scene.folder / name)} (no longer a golden)")
                rewritten.append(scene.folder / name)
    size = sum(p.stat().st_size for p in GOLDEN.rglob("*") if p.is_file())
    print(f"tests/golden holds {size / 1024:.0f} KiB.")
    if worst:
        return worst
    if not rewritten:
        print("goldens unchanged.")
        return 0
    print(f"{len(rewritten)} golden file(s) rewritten. Review the reports, then `git diff --stat "
          "tests/golden` and commit the goldens with the reason they changed"
          + ("." if accept else " (make goldens ACCEPT=1 accepts them with exit 0)."))
    return 0 if accept else 1


if __name__ == "__main__":
    os.chdir(REPO)
    sys.exit(main())
