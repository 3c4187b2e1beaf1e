"""Running a sweep: every variant checked first, then rendered in one session (one GL context,
one stage load and upload; programs compiled once per distinct source; a variant whose scene
inputs match the previous one's reuses the uploaded scene), each into its own folder with the
usual files; then the scores against the baseline, sweep.json, the contact sheet and the
HTML index."""

from __future__ import annotations

import resource
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import closing
from pathlib import Path

from usdrender import log, signals
from usdrender.errors import InputError
from usdrender.sweep.spec import Variant, make_variants

INDEX = "index.html"


def _check_on_stage(stage, variants: list[Variant]) -> None:
    """What needs the stage: cameras and USD variant selections, all before any render."""
    from usdrender.scene.extract import find_camera, select_variants

    for v in variants:
        described = ", ".join(f"{k}={val}" for k, val in v.labels.items())
        try:
            if v.request.camera:
                find_camera(stage, v.request.camera)
            select_variants(stage, v.prepared.variants)
        except InputError as exc:
            raise InputError(f"variant {described}: {exc}") from None


def _row(v: Variant, manifest: dict, render_ms: float, rss_mib: float, peak_rss_mib: float) -> dict:
    passes = manifest["timings_ms"]["passes"]
    return {"name": v.name, "folder": v.name, "params": v.params, "labels": v.labels,
            "pass_ms": passes, "total_ms": sum(passes.values()),
            "reused": manifest.get("reused_passes", []), "render_ms": render_ms,
            "extract_ms": manifest["timings_ms"]["extract"], "rss_mib": rss_mib,
            "peak_rss_mib": peak_rss_mib, "files": [f["file"] for f in manifest["files"]],
            "warnings": manifest["warnings"]}


def _render_serial(session, variants: list[Variant], scorer) -> tuple[list[dict], int]:
    """Every variant in ``session``; each one's files are written on a writer thread while the
    next one renders (copied from the variant before where they are unchanged: sweep/unchanged.py),
    then handed to ``scorer``. Returns the rows and how many files were copied."""
    from usdrender.batch.commit import resident_mib
    from usdrender.render import commit_single_frame
    from usdrender.sweep.parallel import render_one
    from usdrender.sweep.unchanged import UnchangedFiles

    def commit(v: Variant, renderer, frame, manifest: dict) -> dict:
        manifest = commit_single_frame(renderer.writer, frame, manifest, Path(v.request.outdir))
        unchanged.committed(Path(v.request.outdir))
        scorer.committed(v.name)
        return manifest

    rows = []
    unchanged = UnchangedFiles()
    with ThreadPoolExecutor(1, thread_name_prefix="usdrender-writer") as writer:
        pending = []
        for v in variants:
            signals.check()  # a signal stops the sweep between variants, not inside one
            renderer, frame, manifest, render_ms = render_one(session, v.request, v.prepared)
            frame.files = unchanged.substitute(frame.files, Path(v.request.outdir),
                                               renderer.pipeline.spec.output.compression)
            if len(pending) >= 2:  # bound the frames held in memory
                pending[-2][1].result()
            future = writer.submit(commit, v, renderer, frame, manifest)
            pending.append((v, future, render_ms))
            log.detail(f"variant {v.name}: {sum(manifest['timings_ms']['passes'].values()):.0f} ms")
        for v, future, render_ms in pending:
            rows.append(_row(v, future.result(), render_ms, resident_mib(),
                             resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024))
    return rows, unchanged.copied


def run_sweep(base, axes, zipped: bool, baseline: str | None, sheet: list[str], thresholds,
              confirmed: bool, score: str = "flip", workers: int = 1,
              scheduler: str | None = None, reuse: bool = True) -> dict:
    """``score``: flip (the FLIP of beauty.png against the baseline) or none (no comparison
    unless ``thresholds`` ask for one; a score costs about 0.85 s of CPU per 960x540 pair:
    sweep/scoring.py).
    ``workers`` > 1 or ``scheduler``: the variants on local processes or Dask workers
    (sweep/parallel.py). The graph is kept from one variant to the next (framegraph/reuse.py);
    ``reuse``: run only the passes a variant's changes reach; False runs every pass of every
    variant (for timing studies)."""
    from usdrender.batch.lock import FolderLock
    from usdrender.batch.manifests import write_json_atomic
    from usdrender.output.files import check_output_dir
    from usdrender.session import RenderSession
    from usdrender.sweep.html import write_index
    from usdrender.sweep.scoring import Scorer
    from usdrender.sweep.sheet import write_sheet_and_previews

    log.begin_render()
    folder = check_output_dir(Path(base.outdir))
    variants = make_variants(base, axes, zipped, confirmed)
    names = [v.name for v in variants]
    baseline = baseline or names[0]
    if baseline not in names:
        raise InputError(f"--baseline {baseline}: no such variant (variants: {', '.join(names)})")
    started = time.perf_counter()
    phases: dict[str, float] = {}
    rows = []
    with FolderLock(folder), RenderSession() as session, \
            closing(Scorer(folder, baseline, thresholds, score)) as scorer:
        session.reuse_graphs, session.reuse_results = True, reuse
        for v in variants:  # user shaders' errors before the stage is opened
            session.precompile(v.prepared.pipeline)
        session.open_stage(base.stage, base.load_payloads, variants[0].prepared.variants)
        _check_on_stage(session.stage, variants)
        phases["check"] = time.perf_counter() - started
        if workers > 1 or scheduler:
            from usdrender.sweep.parallel import render_variants, session_record

            results = render_variants([v.request for v in variants], workers, scheduler, reuse)
            rows = [_row(v, r["manifest"], r["render_ms"], r["rss_mib"], r["peak_rss_mib"])
                    for v, r in zip(variants, results, strict=True)]
            session_info = {**session_record(results), "reuse_results": reuse}
            for v in variants:
                scorer.committed(v.name)
        else:
            rows, copied = _render_serial(session, variants, scorer)
            session_info = {"stage_opens": session.stage_opens, "programs": len(session.programs),
                            "gl_contexts": 1, "gl_renderer": session.renderer, "reuse_results": reuse,
                            "graphs_built": session.graphs_built, "files_copied": copied}
        phases["render"] = time.perf_counter() - started - phases["check"]
        aovs = sheet or ["beauty"]
        labelled = [(", ".join(f"{k}={val}" for k, val in r["labels"].items()), folder / r["folder"])
                    for r in rows]
        timed: dict[str, float] = {}

        def lay_out() -> tuple[dict, dict]:  # while the worker scores
            mark = time.perf_counter()
            laid_out = write_sheet_and_previews(folder, labelled, aovs)
            timed["sheet"] = time.perf_counter() - mark
            return laid_out

        mark = time.perf_counter()
        scores, (layout, previews) = scorer.results([r["folder"] for r in rows], lay_out)
        phases["sheet"] = timed["sheet"]
        phases["compare"] = time.perf_counter() - mark - timed["sheet"]  # beyond the sheet
        for row, result in zip(rows, scores, strict=True):
            row["compare"] = result
        seconds = time.perf_counter() - started
        session_info["scored_in_worker"] = scorer.in_worker
        summary = {"stage": base.stage, "pipeline": base.pipeline or "default",
                   "keys": [a.key for a in axes], "zip": zipped, "baseline": baseline,
                   "variants": rows, "sheet": {"file": "contact_sheet.png", **layout},
                   "session": session_info, "seconds": seconds, "phases_s": phases,
                   "exit_code": max((r["compare"]["exit_code"] for r in rows), default=0)}
        write_json_atomic(folder / "sweep.json", summary)
        write_index(folder / INDEX, summary, aovs, previews)
    _print_table(summary)
    return summary


def _print_table(summary: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table()
    table.add_column("variant")
    first = summary["variants"][0]["pass_ms"]
    names = sorted({p for r in summary["variants"] for p in [*r["pass_ms"], *r["reused"]]},
                   key=lambda p: list(first).index(p) if p in first else 99)
    for col in ("total ms", *names, "FLIP", "vs baseline"):
        table.add_column(col, justify="right")
    for r in summary["variants"]:
        flip = r["compare"]["flip"]
        table.add_row(r["name"], f"{r['total_ms']:.1f}",
                      *("reused" if p in r["reused"] else f"{r['pass_ms'].get(p, 0):.1f}" for p in names),
                      "–" if flip is None else f"{flip:.4f}", r["compare"]["status"])
    # as wide as the table needs (a column per pass): a cut-off name or figure helps nobody
    natural = Console(width=10_000).measure(table).maximum
    Console(stderr=True, width=max(log.console.width, natural)).print(table)
    s = summary["session"]
    log.info(f"{len(summary['variants'])} variants in {summary['seconds']:.1f} s: one GL context, "
             f"{s['stage_opens']} stage load, {s['programs']} programs")
