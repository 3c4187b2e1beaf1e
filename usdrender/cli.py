"""Command line: `usdrender render`, `usdrender doctor`, `usdrender bench`."""

# ruff: noqa: E402  (the signal handlers go in before the other imports)
from __future__ import annotations

import os
import sys

from usdrender import signals

# The program's first act, before typer and rich (a tenth of a second to import): a signal
# while it starts exits 128 + n with one line, not a traceback or a bare kill. Only when this is
# the program (the `usdrender` script; `python -m usdrender` does it in __main__.py): a process
# that imports the module keeps its own handlers.
if os.path.basename((sys.argv or [""])[0]).split(".")[0] == "usdrender":
    signals.install()

import json
import traceback
from typing import Annotated

import typer
from rich.markup import escape
from typer.core import TyperCommand

from usdrender import __version__, log
from usdrender import cli_options as opt
from usdrender.errors import (
    EXIT_BAD_INPUT,
    EXIT_FRAMES_FAILED,
    EXIT_INTERNAL,
    EXIT_UNUSABLE,
    InputError,
    UnusableInputError,
    UsdRenderError,
)

# Plain (click) help, not rich's panels: those cut option names and help text with an
# ellipsis on narrow terminals; click wraps every word at any width.
app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  rich_markup_mode=None,
                  help="Deferred-shading renderer for USD stages: YAML pipelines in, EXR AOVs "
                       "and an OCIO display image out.")
bench_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None,
                        help="Benchmarks (JSON results).")
app.add_typer(bench_app, name="bench")

_state = {"debug": False}
PIPELINE_HELP = opt.PIPELINE_HELP


def _refuse(message: str) -> None:
    raise InputError(message)


def _check_paths(**paths: str | None) -> None:
    """Paths must be UTF-8: USD, OpenImageIO and OpenColorIO take no other (Python hands
    other bytes over as surrogates, which they cannot encode)."""
    for flag, value in paths.items():
        try:
            (value or "").encode("utf-8")
        except UnicodeEncodeError:
            raise InputError(f"{flag} {os.fsencode(value)!r}: not a UTF-8 path (USD and "
                             "OpenImageIO take only UTF-8 paths)") from None


class _Command(TyperCommand):
    """Lists itself in full in the parent's help (click cuts a summary to fit one line), and
    names its arguments by their metavars alone: `render [OPTIONS] STAGE`, not typer's
    `{stage}` and `stage <str>`."""

    def get_short_help_str(self, limit: int = 45) -> str:
        return " ".join((self.short_help or self.help or "").split("\n\n")[0].split())

    @staticmethod
    def _argument_name(param) -> str:
        name = param.metavar or param.name.upper()
        return name if param.required else f"[{name}]"

    def collect_usage_pieces(self, ctx) -> list[str]:
        pieces = [self.options_metavar] if self.options_metavar else []
        for param in self.get_params(ctx):
            is_argument = param.param_type_name == "argument"
            pieces += [self._argument_name(param)] if is_argument else param.get_usage_pieces(ctx)
        return pieces

    def format_options(self, ctx, formatter) -> None:
        args, opts = [], []
        for param in self.get_params(ctx):
            record = param.get_help_record(ctx)
            if record is None:
                continue
            if param.param_type_name == "argument":
                args.append((self._argument_name(param), record[1]))
            else:
                opts.append(record)
        for title, rows in (("Arguments", args), ("Options", opts)):
            if rows:
                with formatter.section(title):
                    formatter.write_dl(rows)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"usdrender {__version__}")
        raise typer.Exit()


@app.callback()
def main_options(
    debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks for errors.")] = False,
    version: Annotated[bool | None, typer.Option("--version", callback=_version, is_eager=True,
                                                    help="Print the version and exit.")] = None,
) -> None:
    _state["debug"] = debug
    log.configure()  # nothing of an earlier command run in this process (tests) carries over


def _run(fn, *args, **kwargs):
    """Call fn; map errors to one line on stderr and the documented exit code."""
    from usdrender.signals import Interrupted

    try:
        return fn(*args, **kwargs)
    except Interrupted as exc:  # one line: what was complete
        log.console.print(f"[yellow]interrupted:[/yellow] {escape(str(exc))}", soft_wrap=True,
                          markup=True)
        raise typer.Exit(exc.exit_code) from None
    except UsdRenderError as exc:
        if _state["debug"]:
            traceback.print_exc()
        log.error(str(exc))
        log.say("error:", "red", str(exc))
        raise typer.Exit(exc.exit_code) from None
    except BrokenPipeError:  # `usdrender doctor --json | head`: the reader left, not our bug
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        raise typer.Exit(141) from None  # 128 + SIGPIPE, as a shell reports it
    except KeyboardInterrupt:  # outside a render (see usdrender.signals)
        log.console.print("[yellow]interrupted:[/yellow] SIGINT", markup=True)
        raise typer.Exit(130) from None
    except Exception as exc:  # an internal error: still one line unless --debug
        if _state["debug"]:
            traceback.print_exc()
        log.say("internal error:", "red", f"{type(exc).__name__}: {exc} (run with --debug for "
                                          "the traceback)")
        raise typer.Exit(EXIT_INTERNAL) from None


def _check_yaml(pipeline: str | None = None, overrides: list[str] | None = None,
                thresholds: str | None = None) -> None:
    """The YAML a command reads, checked (size, encoding, nesting, aliases, duplicate keys)
    before USD, OpenGL, OCIO or OIIO are imported; the full validation comes later."""
    from pathlib import Path

    from usdrender.pipeline import resolve_pipeline_path
    from usdrender.yaml_safe import parse_value, read_yaml

    if thresholds is None:
        read_yaml(resolve_pipeline_path(pipeline), "pipeline")
    else:
        read_yaml(Path(thresholds), "thresholds file")
    for text in overrides or []:
        parse_value(text.partition("=")[2], f"--set {text}")


def _check_thresholds(path: str | None) -> None:
    """A thresholds file that cannot be used is compare's exit 4, not 2 (images differ)."""
    if path is None:
        return
    try:
        _check_yaml(thresholds=path)
    except InputError as exc:
        raise UnusableInputError(str(exc)) from None


def _preflight(debug: bool, stage: str, shot: opt.ShotOptions, stage_options: opt.StageOptions,
               log_options: opt.LogOptions, compare_config: str | None, shader_cache: str | None,
               paths: dict[str, str | None]) -> None:
    """What render and sweep check before USD, GL or OCIO are used (each one line, exit 2),
    then the log and the shader cache they set up. The YAML is checked before anything heavy
    (OpenImageIO, USD, GL) is imported. ``paths``: the command's own path options."""
    _state["debug"] = _state["debug"] or debug
    _run(_check_paths, STAGE=stage, **{"-o": shot.outdir, "-p": shot.pipeline, **paths,
                                       "--compare-config": compare_config})
    _run(_check_yaml, shot.pipeline, stage_options.set_)
    _run(_check_thresholds, compare_config)
    from usdrender.gpu.shader_cache import use_shader_cache
    from usdrender.output.images import file_datetime

    _run(file_datetime)  # a malformed SOURCE_DATE_EPOCH fails before rendering
    _run(opt.check_time_and_purposes, shot.time, stage_options.purposes)
    _run(log.configure, log_options.quiet, log_options.verbose, log_options.log_file,
         stage_options.strict)
    _run(use_shader_cache, shader_cache)


def _request(stage: str, shot: opt.ShotOptions, stage_options: opt.StageOptions, **more):
    """The RenderRequest of the options render and sweep share (``more``: render's own)."""
    from usdrender.render import RenderRequest

    o = stage_options
    return RenderRequest(stage=stage, pipeline=shot.pipeline, outdir=shot.outdir,
                         camera=shot.camera, resolution=shot.res, time=shot.time,
                         purposes=opt.purposes_tuple(o.purposes), load_payloads=o.payloads,
                         variants=list(o.variant or []), settings=o.settings, conform=o.conform,
                         strict=o.strict, headlight=o.headlight,
                         material_purpose=o.material_purpose, complexity=o.complexity,
                         overrides=list(o.set_ or []), display=o.display, view=o.view, **more)


@app.command(cls=_Command)
@opt.option_groups
def render(
    stage: opt.Stage,
    shot: opt.ShotOptions = opt.RENDER_SHOT,
    frames: Annotated[str | None, typer.Option(
        metavar="SPEC",
        help="Frames as usdrecord takes them: 1:10, 1:10x2, 1,5,9; files get frame numbers.")] = None,
    frame_padding: Annotated[int, typer.Option(
        metavar="N", min=1, max=9, help="Digits in frame numbers.")] = 4,
    stage_options: opt.StageOptions = opt.STAGE_OPTIONS,
    debug: opt.Debug = False,
    compare_to: Annotated[str | None, typer.Option(
        "--compare-to", metavar="DIR",
        help="Then compare OUTDIR with the approved AOVs in this folder (exit codes as usdrender "
             "compare).")] = None,
    compare_config: opt.CompareConfig = None,
    allow_absolute_products: Annotated[bool, typer.Option(
        "--allow-absolute-products", help="Let RenderProducts with absolute productNames write "
                                          "there (render.json lists them); names that lead out "
                                          "of OUTDIR are refused either way.")] = False,
    aov_file: Annotated[str, typer.Option(
        "--aov-file", metavar="LAYOUT",
        help="per-aov: an EXR per AOV; single: every AOV in one multi-layer render.exr (a layer "
             "per AOV, as Nuke reads it). RenderProducts decide for themselves.")] = "per-aov",
    shader_cache: opt.ShaderCache = None,
    resume: Annotated[bool, typer.Option(
        "--resume", "--skip-existing", help="Frame ranges: keep frames whose manifest and files "
                                            "are complete in OUTDIR; render the rest.")] = False,
    force: Annotated[bool, typer.Option(
        help="With --resume: go on although OUTDIR was rendered from another stage, pipeline "
             "or settings.")] = False,
    fail_fast: Annotated[bool, typer.Option(
        "--fail-fast", help="Stop at the first frame that fails (else it is recorded and the "
                            "range goes on).")] = False,
    workers: Annotated[int, typer.Option(
        metavar="N", help="Local worker processes rendering frames of a range in parallel.")] = 1,
    scheduler: Annotated[str | None, typer.Option(
        metavar="ADDRESS",
        help="Dask scheduler address, tcp://HOST:PORT (default: $DASK_SCHEDULER_ADDRESS when "
             "set with --workers unset): frames on its workers.")] = None,
    chunk: Annotated[int, typer.Option(metavar="N", help="Frames per Dask task.")] = 1,
    progress: Annotated[str, typer.Option(
        metavar="MODE", help="Progress of a frame range: auto (a bar on a terminal), bar, json (one line per "
             "frame event on stderr), alf (ALF_PROGRESS n%, as Tractor and husk), none.")] = "auto",
    log_options: opt.LogOptions = opt.LOG_OPTIONS,
) -> None:
    """Render STAGE through a pipeline into OUTDIR."""
    _preflight(debug, stage, shot, stage_options, log_options, compare_config, shader_cache,
               {"--compare-to": compare_to})
    from usdrender.batch.options import check_batch_options
    from usdrender.render import render as do_render

    scheduler = _run(check_batch_options, frames, workers, scheduler, chunk, progress, resume)
    if aov_file not in ("per-aov", "single"):
        _run(_refuse, f"--aov-file {aov_file}: expected per-aov or single")
    thresholds = None
    if compare_to is not None:  # bad thresholds or a missing reference fail before rendering
        from usdrender.compare.run import check_reference

        thresholds = _run(check_reference, compare_to, compare_config)
    req = _request(stage, shot, stage_options, frames=frames, frame_padding=frame_padding,
                   resume=resume, force=force, fail_fast=fail_fast, workers=workers,
                   scheduler=scheduler, chunk=chunk,
                   progress="none" if log_options.quiet and progress == "auto" else progress,
                   allow_absolute_products=allow_absolute_products, aov_file=aov_file)
    from usdrender.signals import stop_on_signals

    with stop_on_signals():
        manifest = _run(do_render, req)
    log.info(summary_line(manifest, shot.outdir))
    failed = manifest.get("frame_counts", {}).get("failed", 0)
    if failed:
        raise typer.Exit(EXIT_FRAMES_FAILED)
    if compare_to is not None:
        from usdrender.compare.run import run_compare

        # the render writes every AOV; the folder decides which of them are approved
        raise typer.Exit(_run(run_compare, compare_to, shot.outdir, thresholds,
                              ignore_extra=True))


def summary_line(manifest: dict, outdir: str) -> str:
    """What a render wrote, in one line."""
    size = f"{manifest['resolution'][0]}x{manifest['resolution'][1]}" if "resolution" in manifest else ""
    counts = manifest.get("frame_counts")
    if counts is None:
        passes = ", ".join(f"{k} {v:.1f} ms" for k, v in manifest["timings_ms"]["passes"].items())
        return f"wrote {len(manifest['files'])} files to {outdir} (1 frame, {size}; {passes})"
    parts = [f"{counts['done']} done"] + [f"{counts[k]} {k}" for k in ("skipped", "failed") if counts[k]]
    return (f"wrote {len(manifest['files'])} files to {outdir}: {counts['requested']} frame(s), "
            f"{', '.join(parts)}{'; ' + size if size else ''}")


@app.command(cls=_Command)
@opt.option_groups
def sweep(
    stage: opt.Stage,
    vary: Annotated[list[str] | None, typer.Option(
        "--vary", metavar="KEY=V1,V2",
        help="A pipeline key (ssao.radius), camera, time, res, complexity or variant:/Prim:set, "
             "and its values (repeatable).")] = None,
    zip_: Annotated[bool, typer.Option(
        "--zip", help="Pair the --vary values (all the same length) instead of every combination.")] = False,
    sweep_file: Annotated[str | None, typer.Option(
        "--sweep", metavar="FILE",
        help="A YAML file: {vary: {KEY: [V1, V2]}, zip, baseline, sheet}.")] = None,
    baseline: Annotated[str | None, typer.Option(
        metavar="NAME",
        help="The variant (folder name) the others are compared with (default: the first).")] = None,
    sheet: Annotated[str | None, typer.Option(
        metavar="AOVS",
        help="AOVs in the contact sheet and the index, comma-separated (default: beauty).")] = None,
    compare_config: opt.CompareConfig = None,
    yes: Annotated[bool, typer.Option("--yes", help="Render more than 100 variants.")] = False,
    score: Annotated[str, typer.Option(
        metavar="METHOD", help="flip: each variant's beauty.png against the baseline's (FLIP mean); none: no "
             "comparison unless --compare-config asks for one.")] = "flip",
    shot: opt.ShotOptions = opt.SWEEP_SHOT,
    stage_options: opt.StageOptions = opt.STAGE_OPTIONS,
    debug: opt.Debug = False,
    shader_cache: opt.ShaderCache = None,
    workers: Annotated[int, typer.Option(
        metavar="N", help="Local worker processes, each with its own GL context, taking variants as they "
             "become free.")] = 1,
    scheduler: Annotated[str | None, typer.Option(
        metavar="ADDRESS",
        help="Dask scheduler address, tcp://HOST:PORT: variants on its workers (the output "
             "folder must be shared).")] = None,
    reuse: Annotated[bool, typer.Option(
        "--reuse/--no-reuse", help="Run only the passes a variant's changes reach, keeping the "
                                   "others' results from the variant before (same pixels); "
                                   "--no-reuse runs every pass of every variant (for timings).")] = True,
    log_options: opt.LogOptions = opt.LOG_OPTIONS,
) -> None:
    """Render STAGE once per combination of values, in one process, each variant in its own
    folder of OUTDIR, with sweep.json, contact_sheet.png and index.html; exit codes as compare
    when --compare-config is given."""
    from usdrender.sweep.parallel import check_sweep_workers
    from usdrender.sweep.run import run_sweep
    from usdrender.sweep.spec import load_sweep_file, parse_vary

    _preflight(debug, stage, shot, stage_options, log_options, compare_config, shader_cache,
               {"--sweep": sweep_file})
    axes = [_run(parse_vary, text) for text in vary or []]
    sheet_aovs = [a.strip() for a in sheet.split(",") if a.strip()] if sheet else None
    if sweep_file:
        spec = _run(load_sweep_file, sweep_file)
        axes += spec["axes"]
        zip_ = zip_ or spec["zip"]
        baseline = baseline or spec["baseline"]
        sheet_aovs = sheet_aovs or spec["sheet"]
    thresholds = None
    if compare_config is not None:
        from usdrender.compare.thresholds import load_thresholds

        thresholds = _run(load_thresholds, compare_config)
    base = _request(stage, shot, stage_options)
    if score not in ("flip", "none"):
        _run(_refuse, f"--score {score}: expected flip or none")
    scheduler = _run(check_sweep_workers, workers, scheduler)
    from usdrender.signals import stop_on_signals

    with stop_on_signals():
        summary = _run(run_sweep, base, axes, zip_, baseline, sheet_aovs, thresholds, yes, score,
                       workers, scheduler, reuse)
    raise typer.Exit(summary["exit_code"])


@app.command(cls=_Command)
def info(
    stage: Annotated[str, typer.Argument(metavar="STAGE", help="USD stage.")],
    json_out: Annotated[bool, typer.Option("--json", help="Machine-readable output.")] = False,
    payloads: Annotated[bool, typer.Option("--payloads/--no-payloads", help="Load payloads.")] = True,
    material_purpose: opt.MaterialPurpose = "preview",
    complexity: opt.Complexity = "low",
) -> None:
    """Cameras, lights, materials, meshes, instancers, render settings, and what is skipped."""
    from usdrender.info import print_info

    _run(_check_paths, STAGE=stage)
    _run(print_info, stage, json_out, payloads, material_purpose, complexity)


@app.command("passes", cls=_Command)
def passes_cmd(
    json_out: Annotated[bool, typer.Option("--json", help="Machine-readable output.")] = False,
    markdown: Annotated[bool, typer.Option("--markdown", help="Markdown tables (docs/passes.md).")] = False,
    builtin_only: Annotated[bool, typer.Option("--builtin-only", help="Leave out plugin passes.")] = False,
) -> None:
    """Every pass type: its input and output ports, AOVs and parameters (types, defaults,
    ranges, descriptions)."""
    from usdrender.catalog import catalog, print_catalog
    from usdrender.catalog import markdown as as_markdown

    if json_out:
        typer.echo(json.dumps(catalog(builtin_only), indent=2))
    elif markdown:
        typer.echo(as_markdown(builtin_only), nl=False)
    else:
        print_catalog()


@app.command("schema", cls=_Command)
def schema_cmd() -> None:
    """The pipeline file's JSON Schema, for editors (`# yaml-language-server: $schema=FILE`)."""
    from usdrender.catalog import schema_text

    typer.echo(schema_text(), nl=False)


@app.command(cls=_Command)
def warmup(
    stage: Annotated[str | None, typer.Argument(
        metavar="STAGE", help="Stage to warm up for (default: the default scene).")] = None,
    pipeline: Annotated[list[str] | None, typer.Option(
        "-p", "--pipeline", metavar="FILE|NAME",
        help=f"{PIPELINE_HELP} Repeatable; default: default.")] = None,
    shader_cache: Annotated[str | None, typer.Option(
        "--shader-cache", metavar="DIR", help="Folder for the driver's compiled-shader cache (default: "
                               "$USDRENDER_SHADER_CACHE, else the driver's own).")] = None,
    res: Annotated[str | None, typer.Option(
        "--res", metavar="WxH", help="Resolution the renders will use (default: the pipeline's).")] = None,
    any_size: Annotated[bool, typer.Option(
        "--any-size", help="Also small frames of every power-of-two class of width and height, "
        "so renders at any resolution start warm (about four times the compile time).")] = False,
    all_aovs: Annotated[bool, typer.Option(
        "--all-aovs", help="Also every AOV the pipeline offers, not only those a render of STAGE "
        "writes (its pipeline's and its RenderProducts'), for renders that ask for more.")] = False,
) -> None:
    """Compile every shader a render of STAGE will use into the shader cache, ahead of time."""
    from usdrender.warmup import warmup as do_warmup

    _run(do_warmup, stage, list(pipeline or []), shader_cache, res, any_size, all_aovs)


@app.command(cls=_Command)
def doctor(
    json_out: Annotated[bool, typer.Option("--json", help="Machine-readable output.")] = False,
) -> None:
    """Report the GL renderer and EGL devices, the versions of USD, OCIO and OIIO, and the OCIO
    config with its displays and views."""
    from usdrender.doctor import report

    ok = _run(report, json_out)
    raise typer.Exit(0 if ok else 2)


@bench_app.command("frame", cls=_Command)
def bench_frame(
    stage: Annotated[str, typer.Option(metavar="FILE", help="Stage to render.")] = "",
    pipeline: opt.BenchPipeline = None,
    res: opt.BenchRes = "1920x1080",
    frames: Annotated[int, typer.Option(
        metavar="N", min=1, max=1000, help="Timed frames after a warm-up.")] = 5,
    json_path: opt.BenchJson = None,
    shadowed: Annotated[bool, typer.Option(
        "--shadowed", help="The shadowed scene instead of --stage: a sun with 4 cascades of 2048², "
        "8 sphere lights with 512² cube maps, a textured dome.")] = False,
    ids: Annotated[bool, typer.Option(
        "--ids", help="Also time the ID and Cryptomatte AOVs against the G-buffer pass.")] = False,
    motion: Annotated[bool, typer.Option(
        "--motion", help="Also time the motion AOV against the G-buffer pass, and the scene's "
        "extraction at the shutter's close against the frame's.")] = False,
    glass: Annotated[bool, typer.Option(
        "--glass", help="The default scene behind three glass panes across the view instead of "
        "--stage: three transparent layers per pixel, for --ids.")] = False,
) -> None:
    """Per-pass milliseconds, G-buffer bytes per pixel and peak memory of one render setup; the
    shadow maps' time against the G-buffer pass and the domes' share of the lighting pass; with
    --ids the ids pass, with --motion the motion pass, against the G-buffer pass."""
    from usdrender.bench.frame import frame_benchmark

    _run(frame_benchmark, stage or None, pipeline, res, frames, json_path, shadowed, ids, motion,
         glass)


@bench_app.command("dome", cls=_Command)
def bench_dome(
    stage: Annotated[str, typer.Option(
        metavar="FILE", help="Stage to render (default: scenes/default.usda).")] = "",
    pipeline: opt.BenchPipeline = None,
    res: opt.BenchRes = "1920x1080",
    frames: Annotated[int, typer.Option(
        metavar="N", min=1, max=1000, help="Timed frames of each resolution after a warm-up.")] = 5,
    resolutions: Annotated[str, typer.Option(
        metavar="LIST", help="Comma-separated lighting.dome_occlusion.resolution values: full, "
        "half, quarter.")] = "full,half,quarter",
    json_path: opt.BenchJson = None,
) -> None:
    """The domes' occlusion resolved per pixel in the lighting pass (full) and in the
    dome_occlusion pass at half and quarter resolution, side by side in one session: maps,
    resolve and the lighting pass's extra work, as ratios to the G-buffer pass."""
    from usdrender.bench.dome import dome_benchmark

    _run(dome_benchmark, stage or None, pipeline, res, frames, resolutions, json_path)


@bench_app.command("quality", cls=_Command)
def bench_quality(
    pipeline: opt.BenchPipeline = None,
    res: opt.BenchRes = "1920x1080",
    frames: Annotated[int, typer.Option(
        metavar="N", min=1, max=1000, help="Timed frames of each quality, alternating.")] = 3,
    json_path: opt.BenchJson = None,
) -> None:
    """quality: fast (the default) against quality: reference on the default scene and the
    shadowed scene: lighting and G-buffer milliseconds of each, FLIP between their pictures."""
    from usdrender.bench.quality import quality_benchmark

    _run(quality_benchmark, pipeline, res, frames, json_path)


@bench_app.command("programs", cls=_Command)
def bench_programs(
    stage: Annotated[str, typer.Option(metavar="FILE", help="Stage to render.")] = "",
    pipeline: Annotated[str | None, typer.Option(
        "-p", "--pipeline", metavar="FILE|NAME", help=PIPELINE_HELP)] = None,
    res: opt.BenchRes = "960x540",
    repeats: Annotated[int, typer.Option(
        metavar="N", min=1, max=20, help="Pairs of processes: an empty cache, then filled.")] = 2,
    json_path: opt.BenchJson = None,
) -> None:
    """What llvmpipe spends compiling each program and at its first draws, and the first
    picture's whole process with an empty and with a filled shader cache."""
    from usdrender.bench.programs import programs_benchmark

    _run(programs_benchmark, stage or None, pipeline, res, repeats, json_path)


@bench_app.command("scene", cls=_Command)
def bench_scene(
    res: opt.BenchRes = "1920x1080",
    frames: Annotated[int, typer.Option(metavar="N", min=1, max=1000, help="Timed frames.")] = 5,
    json_path: opt.BenchJson = None,
) -> None:
    """1M triangles in 1,000 meshes and 100,000 instances: open, extract, upload, draw."""
    from usdrender.bench.scene import scene_benchmark

    _run(scene_benchmark, res, frames, json_path)


@bench_app.command("batch", cls=_Command)
def bench_batch(
    res: opt.BenchRes = "960x540",
    frames: Annotated[int, typer.Option(
        metavar="N", min=20, max=1000, help="Frames of the animated stage.")] = 100,
    json_path: opt.BenchJson = None,
) -> None:
    """Frame ranges as a farm runs them: an animated stage serially, with --workers 2 and on a
    Dask LocalCluster; frame period over pass time, start-up cold and warm, RSS."""
    from usdrender.bench.batch import batch_benchmark

    _run(batch_benchmark, res, frames, json_path)


@bench_app.command("sweep", cls=_Command)
def bench_sweep(
    res: opt.BenchRes = "960x540",
    json_path: opt.BenchJson = None,
) -> None:
    """A 3 x 3 sweep of SSAO and SSR parameters against 9 x one variant's pass time + start-up."""
    from usdrender.bench.sweep import sweep_benchmark

    _run(sweep_benchmark, res, json_path)


@bench_app.command("compare", cls=_Command)
def bench_compare(
    res: opt.BenchRes = "640x360",
    json_path: opt.BenchJson = None,
) -> None:
    """compare of a sweep variant's 11 files with its baseline's: FLIP on every pair (before)
    against FLIP where the pixel metrics leave the verdict open (after), A B A B."""
    from usdrender.bench.compare import compare_benchmark

    _run(compare_benchmark, res, json_path)


@bench_app.command("storm", cls=_Command)
def bench_storm(
    stage: Annotated[str, typer.Option(metavar="FILE", help="Stage to render.")] = "",
    res: Annotated[str, typer.Option(
        "--res", metavar="WxH[,WxH...]", help="Resolutions, comma-separated.")] = "960x540,1920x1080",
    repeats: Annotated[int, typer.Option(
        metavar="N", min=2, max=20, help="Processes of each renderer per resolution, alternating.")] = 2,
    storm_python: Annotated[str | None, typer.Option(
        "--storm-python", metavar="FILE",
        help="Python of a venv with bpy [$USDRENDER_STORM_PYTHON].")] = None,
    storm_ref: Annotated[str | None, typer.Option(
        "--storm-ref", metavar="FILE",
        help="storm_ref.py [$USDRENDER_STORM_REF; ../shared/tools/storm_ref.py].")] = None,
    camera: Annotated[str | None, typer.Option(metavar="PATH", help="Camera prim for both.")] = None,
    json_path: opt.BenchJson = None,
) -> None:
    """Whole `usdrender render` processes against Hydra Storm's (storm_ref.py) on one stage, A B A
    B: from empty shader caches first, then with the caches filled; wall and CPU seconds."""
    from usdrender.bench.storm import storm_benchmark

    _run(storm_benchmark, stage or None, res, repeats, storm_python, storm_ref, camera, json_path)


class _CompareCommand(_Command):
    """compare's usage errors exit 4: its 2 means "the images differ", and a CI job must not
    read a typo in its own command line as a failed comparison."""

    def parse_args(self, ctx, args):
        try:
            return super().parse_args(ctx, args)
        except typer.TyperException as exc:  # click's UsageError and its kinds (exit 2)
            if getattr(exc, "exit_code", None) == EXIT_BAD_INPUT:
                exc.exit_code = EXIT_UNUSABLE
            raise


@app.command("compare", cls=_CompareCommand)
def compare_cmd(
    ref: Annotated[str, typer.Argument(metavar="REF", help="Reference image or folder of EXR/PNG AOVs.")],
    test: Annotated[str, typer.Argument(
        metavar="TEST", help="Test image or folder, matched to REF by relative path.")],
    config: Annotated[str | None, typer.Option("--config", metavar="FILE", help="Thresholds YAML.")] = None,
    report: Annotated[str | None, typer.Option(
        "--report", metavar="DIR", help="Write an HTML report here.")] = None,
    junit: Annotated[str | None, typer.Option(
        "--junit", metavar="FILE", help="Write JUnit XML here.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Results as JSON on stdout.")] = False,
    warn_as_error: Annotated[bool, typer.Option("--warn-as-error", help="Warnings fail (exit 2).")] = False,
    ignore_extra: Annotated[bool, typer.Option(
        "--ignore-extra", help="Images only TEST has are listed, not errors.")] = False,
    channels: Annotated[str | None, typer.Option(
        "--channels", metavar="NAMES",
        help="Compare only these channels, comma-separated (R,G,B): each image's that it has.")] = None,
    debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks for errors.")] = False,
) -> None:
    """Compare AOVs: exit 0 pass, 1 warnings, 2 failure, 3 missing/mismatched, 4 unreadable
    input or a usage error."""
    _state["debug"] = _state["debug"] or debug
    _run(_check_thresholds, config)
    from usdrender.compare.run import run_compare

    raise typer.Exit(_run(run_compare, ref, test, config, report, junit, as_json, warn_as_error,
                          ignore_extra, channels))


@bench_app.command("soak", cls=_Command)
def bench_soak(
    stage: Annotated[str, typer.Option(
        metavar="FILE", help="Stage to render (default: scenes/default.usda).")] = "",
    pipeline: Annotated[str | None, typer.Option(
        "-p", "--pipeline", metavar="FILE|NAME", help=PIPELINE_HELP)] = None,
    res: opt.BenchRes = "320x180",
    frames: Annotated[int, typer.Option(
        metavar="N", min=2, max=100000, help="Frames in the range.")] = 500,
    warmup: Annotated[int, typer.Option(
        metavar="N", min=0, help="Frames before growth is measured.")] = 10,
    json_path: opt.BenchJson = None,
) -> None:
    """Memory over a long frame range: resident memory before every frame of a render, growth
    after the warm-up (target under 2 % over 500 frames)."""
    from usdrender.bench.soak import soak_benchmark

    _run(soak_benchmark, stage or None, pipeline, res, frames, warmup, json_path)


BENCH_MODES = ("forward", "fullscreen", "volumes", "tiled", "clustered")


@bench_app.command("lights", cls=_Command)
def bench_lights(
    count: Annotated[str, typer.Option(
        metavar="COUNTS", help="Comma-separated light counts.")] = "10,100,1000,10000",
    modes: Annotated[str, typer.Option(
        metavar="MODES",
        help="Comma-separated: forward, fullscreen, volumes, tiled, clustered.")] = ",".join(BENCH_MODES),
    res: opt.BenchRes = "1920x1080",
    frames: Annotated[int, typer.Option(
        metavar="N", min=1, max=100, help="Timed frames after a warm-up.")] = 5,
    seed: Annotated[int, typer.Option(
        metavar="N", help="Seed of the scene's random lights and objects.")] = 1,
    save: Annotated[str | None, typer.Option(
        metavar="FILE", help="Also save the scene (first count) as .usda.")] = None,
    unculled_max: Annotated[int, typer.Option(
        metavar="N", help="Skip forward and fullscreen above this many lights.")] = 1000,
    json_path: opt.BenchJson = None,
    kinds: Annotated[str, typer.Option(
        metavar="KINDS",
        help="Comma-separated light kinds mixed in the field: sphere, rect, disk, cylinder.")] = "sphere",
) -> None:
    """Many lights: every lighting mode and forward against the floor, on a field of ~100k
    triangles under N coloured area lights (sphere lights unless --kinds mixes others)."""
    from usdrender.bench.lights import lights_benchmark

    _run(lights_benchmark, count, modes, res, frames, json_path, seed, save, unculled_max, kinds)


def main() -> None:
    signals.install()  # (again: the module may have come in under another program's name)
    from usdrender.memory import tune_for_batch

    tune_for_batch()
    signals.started()  # a signal now raises signals.Stopped: what is held is released
    try:
        app()
    except signals.Stopped as exc:  # outside a render: the one line, 128 + n
        log.console.print(f"[yellow]interrupted:[/yellow] {exc}", markup=True)
        sys.exit(exc.exit_code)
    except SystemExit as exc:
        if (signum := signals.pending()) is not None:  # its Stopped was lost on the way
            stopped = signals.Stopped(signum)
            log.console.print(f"[yellow]interrupted:[/yellow] {stopped}", markup=True)
            sys.exit(stopped.exit_code)
        sys.exit(exc.code)
