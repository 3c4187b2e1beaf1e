"""Command-line options shared by `render` and `sweep` (a sweep's variants start from a render's
options), declared once."""

from __future__ import annotations

import math
from typing import Annotated

import typer

from usdrender.resources import builtin_pipelines

Stage = Annotated[str, typer.Argument(help="USD stage (.usda, .usdc, .usd, .usdz).")]
PIPELINE_HELP = (f"Pipeline YAML file or built-in name: {', '.join(builtin_pipelines())}; "
                 "examples/vignette, examples/heatmap, examples/outline.")
PipelineName = Annotated[str | None, typer.Option("-p", "--pipeline", help=PIPELINE_HELP)]
OutDir = Annotated[str, typer.Option("-o", "--outdir", help="Output folder.")]
CameraOpt = Annotated[str | None, typer.Option("--camera", help="Camera prim path or name.")]
Res = Annotated[str | None, typer.Option("--res", help="Resolution WxH, e.g. 1920x1080.")]
Time = Annotated[float | None, typer.Option("--time", help="USD time code.")]
Purposes = Annotated[str | None, typer.Option(
    "--purposes", help="Purposes to render besides default, comma-separated (default: the "
                       "RenderSettings' includedPurposes, else render).")]
Payloads = Annotated[bool, typer.Option("--payloads/--no-payloads", help="Load payloads.")]
Variants = Annotated[list[str] | None, typer.Option(
    "--variant", help="Variant selection /Prim:set=value (repeatable).")]
Settings = Annotated[str | None, typer.Option(
    "--settings", help="RenderSettings prim (default: the stage's renderSettingsPrimPath).")]
Conform = Annotated[str | None, typer.Option(
    "--conform", help="Aspect-ratio conform policy: expandAperture, cropAperture, "
                      "adjustApertureWidth, adjustApertureHeight, adjustPixelAspectRatio.")]
Strict = Annotated[bool, typer.Option(
    "--strict", help="Treat problems in the stage (skipped prims, broken references) as errors.")]
Headlight = Annotated[bool, typer.Option("--headlight", help="Add a camera headlight.")]
MaterialPurpose = Annotated[str, typer.Option(
    "--material-purpose",
    help="Material binding purpose: preview (as Storm), full (final-frame renderers) or all; "
         "preview and full fall back to all-purpose bindings.")]
Complexity = Annotated[str, typer.Option(
    "--complexity", help="Refinement of subdivision surfaces, as usdrecord's: low (their control "
                         "cage), medium, high or veryhigh (1, 2 or 3 subdivision steps).")]
Sets = Annotated[list[str] | None, typer.Option(
    "--set", help="Override a pipeline value: INSTANCE.KEY=VALUE or SECTION.KEY=VALUE.")]
Display = Annotated[str | None, typer.Option("--display", help="OCIO display.")]
View = Annotated[str | None, typer.Option("--view", help="OCIO view.")]
Debug = Annotated[bool, typer.Option("--debug", help="Show tracebacks for errors.")]
ShaderCache = Annotated[str | None, typer.Option(
    "--shader-cache", help="Folder for the driver's compiled-shader cache, shared between runs "
                           "and machines (default: $USDRENDER_SHADER_CACHE).")]
Quiet = Annotated[bool, typer.Option("-q", "--quiet", help="Only errors on the terminal.")]
Verbose = Annotated[bool, typer.Option("-v", "--verbose", help="A line per frame or variant.")]
LogFile = Annotated[str | None, typer.Option(
    "--log-file", help="Also write every message, with times, to this file.")]
CompareConfig = Annotated[str | None, typer.Option(
    "--compare-config", help="Thresholds YAML (usdrender compare's) for the comparison.")]


def purposes_tuple(text: str | None) -> tuple[str, ...] | None:
    wanted = tuple(p.strip() for p in text.split(",") if p.strip()) if text else None
    return ("default", *wanted) if wanted is not None else None


PURPOSES = ("default", "render", "proxy", "guide")  # UsdGeom's; `default` is always drawn


def check_time_and_purposes(time: float | None, purposes: str | None) -> None:
    """--time and --purposes checked before the stage opens (exit 2 naming the value)."""
    from usdrender.errors import InputError

    if time is not None and not math.isfinite(time):
        raise InputError(f"--time {time}: a time code must be a finite number")
    unknown = sorted(set(purposes_tuple(purposes) or ()) - set(PURPOSES))
    if unknown:
        raise InputError(f"--purposes {purposes}: {', '.join(unknown)} is not a UsdGeom purpose "
                         f"({', '.join(PURPOSES)})")
