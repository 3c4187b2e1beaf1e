"""Command-line options shared by `render` and `sweep` (a sweep's variants start from a render's
options), declared once: the runs of them that both commands list in the same order as fields of
an option group (a dataclass) that a command takes as one parameter (see option_groups), the
others as ``Annotated`` aliases."""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
import typing
from typing import Annotated

import typer

from usdrender.resources import builtin_pipelines

Stage = Annotated[str, typer.Argument(metavar="STAGE",
                                      help="USD stage (.usda, .usdc, .usd, .usdz).")]
PIPELINE_HELP = (f"Pipeline YAML file or built-in name: {', '.join(builtin_pipelines())}; "
                 "examples/vignette, examples/heatmap, examples/outline.")
MaterialPurpose = Annotated[str, typer.Option(
    "--material-purpose", metavar="PURPOSE",
    help="Material binding purpose: preview (as Storm), full (final-frame renderers) or all; "
         "preview and full fall back to all-purpose bindings.")]
Complexity = Annotated[str, typer.Option(
    "--complexity", metavar="LEVEL",
    help="Refinement of subdivision surfaces, as usdrecord's: low (their control cage), medium, "
         "high or veryhigh (1, 2 or 3 subdivision steps).")]
Debug = Annotated[bool, typer.Option("--debug", help="Show tracebacks for errors.")]
BenchRes = Annotated[str, typer.Option("--res", metavar="WxH", help="Resolution.")]
BenchJson = Annotated[str | None, typer.Option("--json", metavar="FILE", help="Write results here.")]
BenchPipeline = Annotated[str | None, typer.Option("-p", "--pipeline", metavar="FILE|NAME",
                                                   help=PIPELINE_HELP)]
ShaderCache = Annotated[str | None, typer.Option(
    "--shader-cache", metavar="DIR",
    help="Folder for the driver's compiled-shader cache, shared between runs and machines "
         "(default: $USDRENDER_SHADER_CACHE).")]
CompareConfig = Annotated[str | None, typer.Option(
    "--compare-config", metavar="FILE",
    help="Thresholds YAML (usdrender compare's) for the comparison.")]


@dataclasses.dataclass(frozen=True)
class ShotOptions:
    """-p, -o, --camera, --res, --time: the pipeline, the output folder and what is framed."""

    pipeline: Annotated[str | None, typer.Option(
        "-p", "--pipeline", metavar="FILE|NAME", help=PIPELINE_HELP)] = None
    outdir: Annotated[str, typer.Option("-o", "--outdir", metavar="DIR", help="Output folder.")] = "out"
    camera: Annotated[str | None, typer.Option(
        "--camera", metavar="PATH|NAME", help="Camera prim path or name.")] = None
    res: Annotated[str | None, typer.Option(
        "--res", metavar="WxH", help="Resolution, e.g. 1920x1080.")] = None
    time: Annotated[float | None, typer.Option("--time", metavar="TIME", help="USD time code.")] = None


@dataclasses.dataclass(frozen=True)
class StageOptions:
    """--purposes to --view: how the stage is read and drawn, the pipeline overrides and the
    OCIO display and view."""

    purposes: Annotated[str | None, typer.Option(
        "--purposes", metavar="PURPOSES",
        help="Purposes to render besides default, comma-separated (default: the RenderSettings' "
             "includedPurposes, else render).")] = None
    payloads: Annotated[bool, typer.Option(
        "--payloads/--no-payloads", help="Load payloads.")] = True
    variant: Annotated[list[str] | None, typer.Option(
        "--variant", metavar="/PRIM:SET=VALUE", help="Select a variant (repeatable).")] = None
    settings: Annotated[str | None, typer.Option(
        "--settings", metavar="PRIM",
        help="RenderSettings prim (default: the stage's renderSettingsPrimPath).")] = None
    conform: Annotated[str | None, typer.Option(
        "--conform", metavar="POLICY",
        help="Aspect-ratio conform policy: expandAperture, cropAperture, adjustApertureWidth, "
             "adjustApertureHeight, adjustPixelAspectRatio.")] = None
    strict: Annotated[bool, typer.Option(
        "--strict", help="Treat problems in the stage (skipped prims, broken references) as "
                         "errors.")] = False
    headlight: Annotated[bool, typer.Option("--headlight", help="Add a camera headlight.")] = False
    material_purpose: MaterialPurpose = "preview"
    complexity: Complexity = "low"
    set_: Annotated[list[str] | None, typer.Option(
        "--set", metavar="KEY=VALUE", help="Override a pipeline value: INSTANCE.KEY=VALUE or "
                                           "SECTION.KEY=VALUE (repeatable).")] = None
    display: Annotated[str | None, typer.Option(
        "--display", metavar="NAME", help="OCIO display.")] = None
    view: Annotated[str | None, typer.Option("--view", metavar="NAME", help="OCIO view.")] = None


@dataclasses.dataclass(frozen=True)
class LogOptions:
    """-q, -v, --log-file: what is said on the terminal and in the log file."""

    quiet: Annotated[bool, typer.Option("-q", "--quiet", help="Only errors on the terminal.")] = False
    verbose: Annotated[bool, typer.Option(
        "-v", "--verbose", help="A line per frame or variant.")] = False
    log_file: Annotated[str | None, typer.Option(
        "--log-file", metavar="FILE",
        help="Also write every message, with times, to this file.")] = None


# the groups' defaults as the commands declare them (module-level: one instance each)
RENDER_SHOT = ShotOptions()
SWEEP_SHOT = ShotOptions(outdir="sweep")
STAGE_OPTIONS = StageOptions()
LOG_OPTIONS = LogOptions()


def option_groups(command):
    """Lets ``command`` take an option group as one parameter, declared with an instance of the
    group as its default (``shot: opt.ShotOptions = opt.SWEEP_SHOT``): typer sees the group's
    fields in its place, in field order, each defaulting to that instance's value, so --help
    lists them where the parameter stands; the command is called with the group built from
    their values."""
    hints = typing.get_type_hints(command, include_extras=True)
    params: list[inspect.Parameter] = []
    groups: dict[str, tuple[type, list[str]]] = {}
    for param in inspect.signature(command).parameters.values():
        group = param.default
        if not dataclasses.is_dataclass(group):
            params.append(param.replace(annotation=hints.get(param.name, param.annotation)))
            continue
        types = typing.get_type_hints(type(group), include_extras=True)
        names = [f.name for f in dataclasses.fields(group)]
        groups[param.name] = (type(group), names)
        params += [inspect.Parameter(name, param.kind, default=getattr(group, name),
                                     annotation=types[name]) for name in names]

    @functools.wraps(command)
    def with_groups(**values):
        for name, (group, names) in groups.items():
            values[name] = group(**{field: values.pop(field) for field in names})
        return command(**values)

    with_groups.__signature__ = inspect.Signature(params)
    with_groups.__annotations__ = {p.name: p.annotation for p in params}
    return with_groups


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
