"""`--report DIR`: one HTML page, the images it shows written as PNG beside it, all atomically.

Colour EXRs are shown through the same OCIO display and view as `beauty.png` (taken from the
render.json beside the images when there is one, else the renderer's defaults), so a reviewer
sees the reference and the test the way the render's display image looks."""

from __future__ import annotations

import html
import json
import re
from pathlib import Path

import numpy as np

from usdrender.compare.core import STATUSES, Result, Summary
from usdrender.compare.load import Image
from usdrender.compare.match import REPORT_MARKER
from usdrender.errors import UsdRenderError
from usdrender.output.colour import ColourManager, ColourSettings
from usdrender.output.files import Staging, check_output_dir
from usdrender.output.images import write_png

# matplotlib's magma at 6 stops: dark = no error, bright = at (or past) the fail threshold
MAGMA = np.array([[0.001, 0.000, 0.014], [0.232, 0.060, 0.437], [0.550, 0.161, 0.506],
                  [0.868, 0.288, 0.409], [0.994, 0.624, 0.427], [0.987, 0.991, 0.750]], np.float32)
NONFINITE_RGB = (1.0, 0.0, 1.0)  # NaN / Inf pixels are magenta in the pictures
MATTE = np.array([[0, 0, 0], [0.55, 0.55, 0.55], [1.0, 0.1, 0.1]], np.float32)  # off, on, differs


def magma(x: np.ndarray) -> np.ndarray:
    """H x W values in [0, 1] -> H x W x 3 colours."""
    pos = np.clip(np.nan_to_num(x, nan=1.0, posinf=1.0), 0, 1) * (len(MAGMA) - 1)
    lo = np.minimum(pos.astype(int), len(MAGMA) - 2)
    f = (pos - lo)[..., None]
    return MAGMA[lo] * (1 - f) + MAGMA[lo + 1] * f


class Views:
    """Turns any AOV into an 8-bit picture; one OCIO processor per source colour space."""

    def __init__(self, settings: ColourSettings):
        self.settings = settings
        self._managers: dict[str, ColourManager] = {}

    def colour(self, image: Image) -> ColourManager:
        space = image.colorspace or self.settings.working_space
        if space not in self._managers:
            try:
                settings = self.settings.model_copy(update={"working_space": space})
                self._managers[space] = ColourManager(settings, tone_mapped=True, warn_twice=False)
            except UsdRenderError:  # a colour space the config lacks: use the render's
                self._managers[space] = ColourManager(self.settings, tone_mapped=True, warn_twice=False)
        return self._managers[space]

    def picture(self, image: Image, data_range: tuple[float, float]) -> np.ndarray:
        rgb_names = image.rgb
        if image.kind == "colour" and rgb_names:
            rgb = self.colour(image).apply(np.nan_to_num(image.take(rgb_names), nan=0, posinf=0, neginf=0))
        elif image.kind == "display" and (rgb_names or len(image.channels) < 3):
            rgb = image.take(rgb_names) if rgb_names else image.pixels[..., :1].repeat(3, -1)
        else:
            names = image.channels[:3]
            values = image.take(names)
            if all(n.startswith("N.") for n in names):  # unit normals: the usual 0.5 + 0.5 n
                values = values * 0.5 + 0.5
            else:  # one scale for reference and test, so brightness differences are real
                lo, hi = data_range
                values = (values - lo) / (hi - lo if hi > lo else 1.0)
            if values.shape[-1] == 1:  # depth, ids: grey
                values = values.repeat(3, -1)
            rgb = np.zeros(values.shape[:2] + (3,), np.float32)
            rgb[..., : values.shape[-1]] = values
        bad = ~np.isfinite(image.pixels).all(-1)
        rgb = np.where(bad[..., None], NONFINITE_RGB, np.clip(np.nan_to_num(rgb), 0, 1))
        return rgb.astype(np.float32)


def colour_of(*roots: Path) -> ColourSettings:
    """The colour settings of a render, from the render.json of the first of roots that has one;
    the renderer's defaults when none has."""
    for root in roots:
        manifest = (root if root.is_dir() else root.parent) / "render.json"
        try:
            colour = json.loads(manifest.read_text())["colour"]
            return ColourSettings(config=colour["config"], display=colour["display"],
                                  view=colour["view"], working_space=colour["working_space"])
        except (OSError, ValueError, KeyError, TypeError):
            continue
    return ColourSettings()


def _data_range(result: Result) -> tuple[float, float]:
    values = result.ref_image.pixels[..., :3]
    finite = values[np.isfinite(values)]
    return (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)


def _slug(index: int, name: str) -> str:
    return f"{index:03d}_{re.sub(r'[^A-Za-z0-9.-]+', '_', name)}"


def _fmt(value) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.4g}"
    return html.escape(str(value))


def write_report(summary: Summary, folder: str | Path, colour: ColourSettings | None = None) -> Path:
    """Write DIR/index.html and its PNGs; returns the page's path. Needs compare(keep_maps=True).
    colour: how colour EXRs are displayed; by default as the render under test (its render.json)."""
    folder = check_output_dir(Path(folder))
    views = Views(colour or colour_of(summary.test, summary.ref))
    sections = []
    with Staging(folder) as staging:
        for i, result in enumerate(summary.results):
            figures = []
            slug = _slug(i, result.name)
            if result.ref_image is not None and result.test_image is not None:
                rng = _data_range(result)
                for label, image in (("reference", result.ref_image), ("test", result.test_image)):
                    file = f"{slug}.{label[:4].rstrip('e')}.png"
                    write_png(staging.temp_path(file), views.picture(image, rng))
                    figures.append((label, file))
                m = result.metrics
                if m is not None:
                    if m.flip_map is not None:
                        heat, label = m.flip_map, f"FLIP ({m.flip_mode.upper()}) error map"
                    else:
                        th = result.thresholds
                        heat = magma(m.error_map / max(th.fail, 1e-30))
                        what = "|test − ref| / max(|ref|, 1)" if th.relative else "|test − ref|"
                        label = f"{what} (bright = fail threshold {th.fail:g})"
                    file = f"{slug}.diff.png"
                    write_png(staging.temp_path(file), heat)
                    figures.append((label, file))
                if result.matte is not None:
                    worst = next(p["prim"] for p in result.prims if p["id"])
                    file = f"{slug}.matte.png"
                    write_png(staging.temp_path(file), MATTE[result.matte])
                    figures.append((f"matte of {worst} (grey: the prim in either render, red: its "
                                    "differing pixels)", file))
            sections.append(_section(i, result, figures))
        page = _page(summary, sections)
        staging.temp_path("index.html").write_text(page, encoding="utf-8")
        staging.temp_path(REPORT_MARKER).write_text("written by usdrender compare --report\n")
        staging.commit()
    return folder / "index.html"


def _section(index: int, r: Result, figures: list[tuple[str, str]]) -> str:
    figs = "".join(f'<figure><img src="{html.escape(f)}" alt="{html.escape(label)}">'
                   f"<figcaption>{html.escape(label)}</figcaption></figure>" for label, f in figures)
    rows = ""
    if r.metrics is not None:
        m = r.metrics
        head = "".join(f"<th>{html.escape(c)}</th>" for c in m.channels)
        for key in ("mean_abs", "rms", "max_abs"):
            cells = "".join(f"<td>{_fmt(m.per_channel[c][key])}</td>" for c in m.channels)
            rows += f"<tr><th>{key}</th>{cells}<td>{_fmt(getattr(m, key))}</td></tr>"
        rows = f"<table class=metrics><tr><th></th>{head}<th>all</th></tr>{rows}</table>"
        th = r.thresholds
        facts = [("PSNR (dB)", "∞" if m.psnr is None else f"{m.psnr:.2f}"),
                 ("FLIP mean", _fmt(m.flip_mean) + (f" ({m.flip_mode.upper()})" if m.flip_mode else "")),
                 (f"pixels over fail {th.fail:g}", f"{m.fail_percent:.3g}% (allowed {th.failpercent:g}%)"),
                 (f"pixels over warn {th.warn:g}", f"{m.warn_percent:.3g}% (allowed {th.warnpercent:g}%)"),
                 ("non-finite pixels", str(m.nonfinite_pixels))]
        rows += "<dl>" + "".join(f"<dt>{k}</dt><dd>{html.escape(v)}</dd>" for k, v in facts) + "</dl>"
    if r.prims:
        cells = "".join(f"<tr><td class=prim>{html.escape(p['prim'])}</td><td>{p['pixels']}</td>"
                        f"<td>{100 * p['share']:.1f} %</td></tr>" for p in r.prims)
        rows += ("<table class=prims><tr><th>prim</th><th>differing pixels</th><th>share</th></tr>"
                 f"{cells}</table>")
    if r.notes:
        rows += "".join(f"<p class=note>{html.escape(n)}</p>" for n in r.notes)
    size = f"{r.size[0]}×{r.size[1]}, " if r.size else ""
    what = f"{size}{', '.join(r.channels)}, {r.kind}" if r.channels else ""
    return (f'<section class="aov {r.status}" id="aov{index}" data-status="{r.status}" '
            f'data-name="{html.escape(r.name)}"><h2><span class="verdict">{r.status.upper()}</span> '
            f"{html.escape(r.name)}</h2><p class=what>{html.escape(what)}</p>"
            f"<p class=message>{html.escape(r.message)}</p><div class=figs>{figs}</div>{rows}</section>")


CSS = """body{font:14px system-ui,sans-serif;margin:1.5em;background:#fafafa;color:#222}
table{border-collapse:collapse}td,th{padding:2px 8px;border:1px solid #ddd;text-align:right}
.figs{display:flex;gap:12px;flex-wrap:wrap}figure{margin:0}figcaption{font-size:12px;color:#555}
img{image-rendering:pixelated;min-width:192px;border:1px solid #ccc;background:#000}
section.aov{background:#fff;border-left:6px solid #888;padding:8px 16px;margin:16px 0}
.pass{border-color:#2a2!important}.warn{border-color:#e90!important}.fail,.mismatch{border-color:#d22!important}
.missing,.unmatched,.unreadable{border-color:#a2a!important}
dl{display:grid;grid-template-columns:auto 1fr;gap:2px 12px}
dt{color:#555}dd{margin:0}td.prim{text-align:left;font-family:ui-monospace,monospace}
.note{color:#555;font-size:12px}"""


def _page(summary: Summary, sections: list[str]) -> str:
    counts = summary.counts
    cells = "".join(f'<tr class="{s}"><th>{s}</th><td data-count="{s}">{counts[s]}</td></tr>'
                    for s in STATUSES)
    worst = "".join(f'<li><a href="#aov{i}">{html.escape(r.name)}</a> '
                    f'<span class="{r.status}">{r.status}</span>: {html.escape(r.message)}</li>'
                    for i, r in enumerate(summary.results))
    return (f"<!doctype html><html lang=en><head><meta charset=utf-8>"
            f"<title>usdrender compare: {html.escape(summary.line())}</title><style>{CSS}</style></head>"
            f"<body><h1>usdrender compare</h1><p>reference <code>{html.escape(str(summary.ref))}</code>, "
            f"test <code>{html.escape(str(summary.test))}</code>, thresholds "
            f"<code>{html.escape(summary.config or 'defaults')}</code></p>"
            f'<p id=summary data-exit="{summary.exit_code}" data-total="{len(summary.results)}">'
            f"{html.escape(summary.line())}</p><table class=counts>{cells}</table>"
            f"<h2>Worst first</h2><ol>{worst}</ol>{''.join(sections)}</body></html>\n")
