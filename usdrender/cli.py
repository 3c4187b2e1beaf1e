"""Command line: `usdrender render`, `usdrender doctor`, `usdrender bench`."""

from __future__ import annotations

import json
import sys
import traceback
from typing import Annotated

import typer

from usdrender import __version__, log
from usdrender import cli_options as opt
from usdrender.errors import EXIT_FRAMES_FAILED, EXIT_INTERNAL, UsdRenderError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Deferred-shading renderer for USD stages: YAML pipelines in, EXR AOVs "
                       "and an OCIO display image out.")
bench_app = typer.Typer(no_args_is_help=True, help="Benchmarks (JSON results).")
app.add_typer(bench_app, name="bench")

_state = {"debug": False}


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


def _run(fn, *args, **kwargs):
    """Call fn; map errors to one line on stderr and the documented exit code."""
    try:
        return fn(*args, **kwargs)
    except UsdRenderError as exc:
        if _state["debug"]:
            traceback.print_exc()
        log.error(str(exc))
        log.console.print(f"[red]error:[/red] {exc}", soft_wrap=True, markup=True)
        raise typer.Exit(exc.exit_code) from None
    except KeyboardInterrupt:
        raise typer.Exit(130) from None
    except Exception as exc:  # an internal error: still one line unless --debug
        if _state["debug"]:
            traceback.print_exc()
        log.console.print(f"[red]internal error:[/red] {type(exc).__name__}: {exc} "
                          "(run with --debug for the traceback)", soft_wrap=True)
        raise typer.Exit(EXIT_INTERNAL) from None


@app.command()
def render(
    stage: opt.Stage,
    pipeline: opt.PipelineName = None,
    outdir: opt.OutDir = "out",
    camera: opt.CameraOpt = None,
    res: opt.Res = None,
    time: opt.Time = None,
    frames: Annotated[str | None, typer.Option(
        help="Frames as usdrecord takes them: 1:10, 1:10x2, 1,5,9; files get frame numbers.")] = None,
    frame_padding: Annotated[int, typer.Option(min=1, max=9, help="Digits in frame numbers.")] = 4,
    purposes: opt.Purposes = None,
    payloads: opt.Payloads = True,
    variant: opt.Variants = None,
    settings: opt.Settings = None,
    conform: opt.Conform = None,
    strict: opt.Strict = False,
    headlight: opt.Headlight = False,
    material_purpose: opt.MaterialPurpose = "preview",
    set_: opt.Sets = None,
    display: opt.Display = None,
    view: opt.View = None,
    debug: opt.Debug = False,
    compare_to: Annotated[str | None, typer.Option(
        "--compare-to", help="Then compare OUTDIR with the approved AOVs in this folder (exit codes "
                             "as usdrender compare).")] = None,
    compare_config: opt.CompareConfig = None,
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
        help="Local worker processes rendering frames of a range in parallel.")] = 1,
    scheduler: Annotated[str | None, typer.Option(
        help="Dask scheduler address, tcp://HOST:PORT (default: $DASK_SCHEDULER_ADDRESS when "
             "set with --workers unset): frames on its workers.")] = None,
    chunk: Annotated[int, typer.Option(help="Frames per Dask task.")] = 1,
    progress: Annotated[str, typer.Option(
        help="Progress of a frame range: auto (a bar on a terminal), bar, json (one line per "
             "frame event on stderr), alf (ALF_PROGRESS n%, as Tractor and husk), none.")] = "auto",
    quiet: opt.Quiet = False,
    verbose: opt.Verbose = False,
    log_file: opt.LogFile = None,
) -> None:
    """Render STAGE through a pipeline into OUTDIR."""
    from usdrender.render import RenderRequest
    from usdrender.render import render as do_render

    _state["debug"] = _state["debug"] or debug
    from usdrender.batch.options import check_batch_options
    from usdrender.gpu.shader_cache import use_shader_cache

    _run(log.configure, quiet, verbose, log_file)
    _run(use_shader_cache, shader_cache)
    scheduler = _run(check_batch_options, frames, workers, scheduler, chunk, progress, resume)
    thresholds = None
    if compare_to is not None:  # bad thresholds or a missing reference fail before rendering
        from usdrender.compare.run import check_reference

        thresholds = _run(check_reference, compare_to, compare_config)
    req = RenderRequest(stage=stage, pipeline=pipeline, outdir=outdir, camera=camera,
                        resolution=res, time=time, frames=frames, frame_padding=frame_padding,
                        headlight=headlight, overrides=list(set_ or []), display=display, view=view,
                        purposes=opt.purposes_tuple(purposes),
                        load_payloads=payloads, variants=list(variant or []), strict=strict,
                        settings=settings, conform=conform, material_purpose=material_purpose,
                        resume=resume, force=force, fail_fast=fail_fast, workers=workers,
                        scheduler=scheduler, chunk=chunk,
                        progress="none" if quiet and progress == "auto" else progress)
    manifest = _run(do_render, req)
    log.info(summary_line(manifest, outdir))
    failed = manifest.get("frame_counts", {}).get("failed", 0)
    if failed:
        raise typer.Exit(EXIT_FRAMES_FAILED)
    if compare_to is not None:
        from usdrender.compare.run import run_compare

        # the render writes every AOV; the folder decides which of them are approved
        raise typer.Exit(_run(run_compare, compare_to, outdir, thresholds, ignore_extra=True))


def _refuse(message: str) -> None:
    from usdrender.errors import InputError

    raise InputError(message)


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


@app.command()
def sweep(
    stage: opt.Stage,
    vary: Annotated[list[str] | None, typer.Option(
        "--vary", help="KEY=V1,V2,...: a pipeline key (ssao.radius), camera, time, res or "
                       "variant:/Prim:set, and its values (repeatable).")] = None,
    zip_: Annotated[bool, typer.Option(
        "--zip", help="Pair the --vary values (all the same length) instead of every combination.")] = False,
    sweep_file: Annotated[str | None, typer.Option(
        "--sweep", help="A YAML file: {vary: {KEY: [V1, V2]}, zip, baseline, sheet}.")] = None,
    baseline: Annotated[str | None, typer.Option(
        help="The variant (folder name) the others are compared with (default: the first).")] = None,
    sheet: Annotated[str | None, typer.Option(
        help="AOVs in the contact sheet and the index, comma-separated (default: beauty).")] = None,
    compare_config: opt.CompareConfig = None,
    yes: Annotated[bool, typer.Option("--yes", help="Render more than 100 variants.")] = False,
    score: Annotated[str, typer.Option(
        help="flip: each variant's beauty.png against the baseline's (FLIP mean); none: no "
             "comparison unless --compare-config asks for one.")] = "flip",
    pipeline: opt.PipelineName = None,
    outdir: opt.OutDir = "sweep",
    camera: opt.CameraOpt = None,
    res: opt.Res = None,
    time: opt.Time = None,
    purposes: opt.Purposes = None,
    payloads: opt.Payloads = True,
    variant: opt.Variants = None,
    settings: opt.Settings = None,
    conform: opt.Conform = None,
    strict: opt.Strict = False,
    headlight: opt.Headlight = False,
    material_purpose: opt.MaterialPurpose = "preview",
    set_: opt.Sets = None,
    display: opt.Display = None,
    view: opt.View = None,
    debug: opt.Debug = False,
    shader_cache: opt.ShaderCache = None,
    quiet: opt.Quiet = False,
    verbose: opt.Verbose = False,
    log_file: opt.LogFile = None,
) -> None:
    """Render STAGE once per combination of values, in one process, each variant in its own
    folder of OUTDIR, with sweep.json, contact_sheet.png and index.html; exit codes as compare
    when --compare-config is given."""
    from usdrender.gpu.shader_cache import use_shader_cache
    from usdrender.render import RenderRequest
    from usdrender.sweep.run import run_sweep
    from usdrender.sweep.spec import load_sweep_file, parse_vary

    _state["debug"] = _state["debug"] or debug
    _run(log.configure, quiet, verbose, log_file)
    _run(use_shader_cache, shader_cache)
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
    base = RenderRequest(stage=stage, pipeline=pipeline, outdir=outdir, camera=camera,
                         resolution=res, time=time, headlight=headlight, overrides=list(set_ or []),
                         display=display, view=view, purposes=opt.purposes_tuple(purposes),
                         load_payloads=payloads, variants=list(variant or []), strict=strict,
                         settings=settings, conform=conform, material_purpose=material_purpose)
    if score not in ("flip", "none"):
        _run(_refuse, f"--score {score}: expected flip or none")
    summary = _run(run_sweep, base, axes, zip_, baseline, sheet_aovs, thresholds, yes, score)
    raise typer.Exit(summary["exit_code"])


@app.command()
def info(
    stage: Annotated[str, typer.Argument(help="USD stage.")],
    json_out: Annotated[bool, typer.Option("--json", help="Machine-readable output.")] = False,
    payloads: Annotated[bool, typer.Option("--payloads/--no-payloads", help="Load payloads.")] = True,
    material_purpose: opt.MaterialPurpose = "preview",
) -> None:
    """Cameras, lights, materials, meshes, instancers, render settings, and what is skipped."""
    from usdrender.info import print_info

    _run(print_info, stage, json_out, payloads, material_purpose)


@app.command("passes")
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


@app.command("schema")
def schema_cmd() -> None:
    """The pipeline file's JSON Schema, for editors (`# yaml-language-server: $schema=FILE`)."""
    from usdrender.catalog import schema_text

    typer.echo(schema_text(), nl=False)


@app.command()
def warmup(
    stage: Annotated[str | None, typer.Argument(help="Stage to warm up for (default: the "
                                                     "default scene).")] = None,
    pipeline: Annotated[list[str] | None, typer.Option(
        "-p", "--pipeline", help="Pipeline file or built-in name (repeatable; default: default).")] = None,
    shader_cache: Annotated[str | None, typer.Option(
        "--shader-cache", help="Folder for the driver's compiled-shader cache (default: "
                               "$USDRENDER_SHADER_CACHE, else the driver's own).")] = None,
    res: Annotated[str | None, typer.Option(
        "--res", help="Resolution the renders will use, WxH (default: the pipeline's).")] = None,
) -> None:
    """Compile every shader a render of STAGE will use into the shader cache, ahead of time."""
    from usdrender.warmup import warmup as do_warmup

    _run(do_warmup, stage, list(pipeline or []), shader_cache, res)


@app.command()
def doctor() -> None:
    """Report the GL renderer and the versions of USD, OCIO, OIIO and the OCIO config."""
    from usdrender.doctor import report

    ok = _run(report)
    raise typer.Exit(0 if ok else 2)


@bench_app.command("frame")
def bench_frame(
    stage: Annotated[str, typer.Option(help="Stage to render.")] = "",
    pipeline: Annotated[str | None, typer.Option("-p", "--pipeline")] = None,
    res: Annotated[str, typer.Option("--res")] = "1920x1080",
    frames: Annotated[int, typer.Option(min=1, max=1000, help="Timed frames after a warm-up.")] = 5,
    json_path: Annotated[str | None, typer.Option("--json", help="Write results here.")] = None,
) -> None:
    """Per-pass milliseconds, G-buffer bytes per pixel and peak memory of one render setup."""
    from usdrender.bench import frame_benchmark

    _run(frame_benchmark, stage or None, pipeline, res, frames, json_path)


@bench_app.command("scene")
def bench_scene(
    res: Annotated[str, typer.Option("--res")] = "1920x1080",
    frames: Annotated[int, typer.Option(min=1, max=1000)] = 5,
    json_path: Annotated[str | None, typer.Option("--json", help="Write results here.")] = None,
) -> None:
    """1M triangles in 1,000 meshes and 100,000 instances: open, extract, upload, draw."""
    from usdrender.bench_scene import scene_benchmark

    _run(scene_benchmark, res, frames, json_path)


@bench_app.command("batch")
def bench_batch(
    res: Annotated[str, typer.Option("--res")] = "960x540",
    frames: Annotated[int, typer.Option(min=20, max=1000, help="Frames of the animated stage.")] = 100,
    json_path: Annotated[str | None, typer.Option("--json", help="Write results here.")] = None,
) -> None:
    """Frame ranges as a farm runs them: an animated stage serially, with --workers 2 and on a
    Dask LocalCluster; frame period over pass time, start-up cold and warm, RSS."""
    from usdrender.bench_batch import batch_benchmark

    _run(batch_benchmark, res, frames, json_path)


@bench_app.command("sweep")
def bench_sweep(
    res: Annotated[str, typer.Option("--res")] = "960x540",
    json_path: Annotated[str | None, typer.Option("--json", help="Write results here.")] = None,
) -> None:
    """A 3 x 3 sweep of SSAO and SSR parameters against 9 x one variant's pass time + start-up."""
    from usdrender.bench_sweep import sweep_benchmark

    _run(sweep_benchmark, res, json_path)


@app.command("compare")
def compare_cmd(
    ref: Annotated[str, typer.Argument(help="Reference image or folder of EXR/PNG AOVs.")],
    test: Annotated[str, typer.Argument(help="Test image or folder, matched to REF by relative path.")],
    config: Annotated[str | None, typer.Option("--config", help="Thresholds YAML.")] = None,
    report: Annotated[str | None, typer.Option("--report", help="Write an HTML report here.")] = None,
    junit: Annotated[str | None, typer.Option("--junit", help="Write JUnit XML here.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Results as JSON on stdout.")] = False,
    warn_as_error: Annotated[bool, typer.Option("--warn-as-error", help="Warnings fail (exit 2).")] = False,
    ignore_extra: Annotated[bool, typer.Option(
        "--ignore-extra", help="Images only TEST has are listed, not errors.")] = False,
    debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks for errors.")] = False,
) -> None:
    """Compare AOVs: exit 0 pass, 1 warnings, 2 failure, 3 missing/mismatched, 4 unreadable."""
    from usdrender.compare.run import run_compare

    _state["debug"] = _state["debug"] or debug
    raise typer.Exit(_run(run_compare, ref, test, config, report, junit, as_json, warn_as_error,
                          ignore_extra))


BENCH_MODES = ("forward", "fullscreen", "volumes", "tiled", "clustered")


@bench_app.command("lights")
def bench_lights(
    count: Annotated[str, typer.Option(help="Comma-separated light counts.")] = "10,100,1000,10000",
    modes: Annotated[str, typer.Option(help="Comma-separated: forward, fullscreen, volumes, tiled, "
                                            "clustered.")] = ",".join(BENCH_MODES),
    res: Annotated[str, typer.Option("--res")] = "1920x1080",
    frames: Annotated[int, typer.Option(min=1, max=100, help="Timed frames after a warm-up.")] = 5,
    seed: Annotated[int, typer.Option(help="Seed of the scene's random lights and objects.")] = 1,
    save: Annotated[str | None, typer.Option(help="Also save the scene (first count) as .usda.")] = None,
    unculled_max: Annotated[int, typer.Option(
        help="Skip forward and fullscreen above this many lights.")] = 1000,
    json_path: Annotated[str | None, typer.Option("--json", help="Write results here.")] = None,
    kinds: Annotated[str, typer.Option(help="Comma-separated light kinds mixed in the field: "
                                            "sphere, rect, disk, cylinder.")] = "sphere",
) -> None:
    """Many lights: every lighting mode and forward against the floor, on a field of ~100k
    triangles under N coloured area lights (sphere lights unless --kinds mixes others)."""
    from usdrender.bench_lights import lights_benchmark

    _run(lights_benchmark, count, modes, res, frames, json_path, seed, save, unculled_max, kinds)


def main() -> None:
    from usdrender.memory import tune_for_batch

    tune_for_batch()
    try:
        app()
    except SystemExit as exc:
        sys.exit(exc.code)
