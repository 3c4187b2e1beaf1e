"""A render request checked before a stage is opened: its pipeline (loaded and validated), its
frames, variant selections and output folder. What the stage then decides with it is
usdrender/plan.py's RenderPlan."""

from __future__ import annotations

from dataclasses import dataclass

from usdrender.errors import InputError
from usdrender.pipeline import Pipeline
from usdrender.plan import check_memory, parse_variant


@dataclass
class PreparedRequest:
    """A render request checked without USD or GL: its pipeline, frames and output folder."""

    pipeline: Pipeline
    times: list[float] | None  # None: one frame at --time (or the stage's start)
    variants: list[tuple[str, str, str]]
    outdir: object  # pathlib.Path


def prepare(req) -> PreparedRequest:
    """Everything about a request that can be refused before a stage is opened."""
    from pathlib import Path

    from usdrender.frames import parse_frames
    from usdrender.output.files import check_output_dir
    from usdrender.pipeline import load_pipeline
    from usdrender.scene.camera import CONFORM_POLICIES
    from usdrender.scene.materials import purpose_token
    from usdrender.scene.subdivision import check_complexity

    overrides = list(req.overrides)
    if req.display:
        overrides.append(f"colour.display={req.display}")
    if req.view:
        overrides.append(f"colour.view={req.view}")
    pipeline = load_pipeline(req.pipeline, overrides, req.resolution)
    ssaa = pipeline.spec.ssaa
    check_memory(pipeline, pipeline.spec.resolution[0] * ssaa, pipeline.spec.resolution[1] * ssaa)
    variants = [parse_variant(v) for v in req.variants]
    times = parse_frames(req.frames) if req.frames else None
    if req.conform is not None and req.conform not in CONFORM_POLICIES:
        raise InputError(f"--conform {req.conform}: expected one of {', '.join(CONFORM_POLICIES)}")
    purpose_token(req.material_purpose)  # an unknown purpose: exit 2 before the stage opens
    check_complexity(req.complexity)
    outdir = check_output_dir(Path(req.outdir))
    return PreparedRequest(pipeline, times, variants, outdir)
