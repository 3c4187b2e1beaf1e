"""The command-line face of compare, shared by `usdrender compare` and `render --compare-to`."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import typer
from rich.console import Console

from usdrender.compare.core import Result, Summary, compare
from usdrender.compare.match import NoImagesError, images_in
from usdrender.compare.thresholds import EXIT_UNREADABLE, ThresholdConfig, load_thresholds
from usdrender.errors import InputError, UsdRenderError
from usdrender.output.files import check_output_dir

LABEL = {"pass": "[green]PASS[/green]", "warn": "[yellow]WARN[/yellow]", "fail": "[red]FAIL[/red]",
         "skipped": "SKIP", "missing": "[magenta]MISSING[/magenta]",
         "unmatched": "[magenta]UNMATCHED[/magenta]",
         "mismatch": "[red]MISMATCH[/red]", "unreadable": "[magenta]UNREADABLE[/magenta]"}


def _finite(value):
    """JSON has no Infinity; non-finite numbers become null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value


def summary_json(summary: Summary) -> str:
    return json.dumps(_finite(summary.as_dict()), indent=2)


def _line(r: Result):
    """The coloured verdict, then the file names and message as plain text (a file may be
    called `[red]x[/red].exr`: rich must not read it as markup)."""
    from rich.text import Text

    m = r.metrics
    nums = ""
    if m is not None:
        flip = f", flip {m.flip_mean:.4f}" if m.flip_mean is not None else ""
        nums = f" (max {m.max_abs:.3g}, rms {m.rms:.3g}, over fail {m.fail_percent:.2g}%{flip})"
    notes = f" ({'; '.join(r.notes)})" if r.notes else ""
    return Text.assemble(Text.from_markup(LABEL[r.status]), f" {r.name}{nums}: {r.message}{notes}")


class OutputError(UsdRenderError):
    """The report or JUnit file cannot be written: exit 4, apart from the verdicts 1-3."""

    exit_code = EXIT_UNREADABLE


def writable(folder: Path) -> None:
    try:
        check_output_dir(folder)
    except InputError as exc:
        raise OutputError(str(exc)) from None


def check_junit_path(junit: str) -> None:
    """--junit names a file: a folder (or a name ending in /) there is a usage error, exit 4,
    never the 2 that says the images differ."""
    path = Path(junit)
    if junit.endswith(("/", os.sep)) or path.is_dir():
        raise OutputError(f"--junit {junit}: names a folder; give the path of the JUnit XML file to "
                          "write")
    writable(path.parent)


def check_reference(folder: str | Path, config: str | None) -> ThresholdConfig:
    """For `render --compare-to`: the approved folder holds images and the thresholds load."""
    folder = Path(folder)
    if not folder.is_dir():
        from usdrender.compare.load import UnreadableError

        raise UnreadableError(f"--compare-to {folder}: no such folder")
    if not images_in(folder):
        raise NoImagesError(f"--compare-to {folder}: no EXR or PNG images in this folder")
    return load_thresholds(config)


def run_compare(ref: str | Path, test: str | Path, config: str | ThresholdConfig | None = None,
                report: str | None = None, junit: str | None = None, as_json: bool = False,
                warn_as_error: bool = False, ignore_extra: bool = False,
                channels: str | None = None) -> int:
    """Compare, write what was asked for, print, and return the exit code."""
    if report is not None:  # before any work
        writable(Path(report))
    if junit is not None:
        check_junit_path(junit)
    picked = tuple(c.strip() for c in channels.split(",") if c.strip()) if channels else None
    if channels is not None and not picked:
        raise OutputError(f"--channels {channels!r}: name channels, e.g. R,G,B")
    summary = compare(ref, test, config, warn_as_error=warn_as_error, ignore_extra=ignore_extra,
                      keep_maps=report is not None, channels=picked)
    try:  # what cannot be written is exit 4, apart from the verdicts
        if report is not None:
            from usdrender.compare.report import write_report

            page = write_report(summary, report)
        if junit is not None:
            from usdrender.compare.junit import write_junit

            write_junit(summary, junit)
    except InputError as exc:
        raise OutputError(str(exc)) from None
    if as_json:
        typer.echo(summary_json(summary))
    else:
        from rich.text import Text

        out = Console(highlight=False, soft_wrap=True, emoji=False)
        for r in summary.results:
            out.print(_line(r))
        out.print(Text(summary.line() + (f"; report {page}" if report is not None else "")))
    return summary.exit_code
