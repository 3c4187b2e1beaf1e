"""`usdrender doctor`: what this machine gives the renderer (as a table, or --json)."""

from __future__ import annotations

import json
import platform

from rich.table import Table

from usdrender import __version__, log


def _colour() -> dict:
    from usdrender.errors import UsdRenderError
    from usdrender.output.colour import ColourManager, ColourSettings

    try:
        colour = ColourManager(ColourSettings(), tone_mapped=True, warn_twice=False)
    except UsdRenderError as exc:
        return {"error": str(exc)}
    cfg = colour.config
    return {**colour.describe(),
            "default_display": cfg.getDefaultDisplay(),
            "default_view": cfg.getDefaultView(cfg.getDefaultDisplay()),
            "displays": {d: list(cfg.getViews(d)) for d in cfg.getDisplays()}}


def _gl() -> dict:
    from usdrender.errors import UsdRenderError
    from usdrender.gpu.egl_devices import egl_devices

    devices, problem = egl_devices()
    out: dict = {"egl_devices": devices, "egl_devices_problem": problem}
    try:
        from usdrender.gpu.context import create_context, renderer_string

        ctx = create_context()
        out.update(renderer=renderer_string(ctx), vendor=ctx.info["GL_VENDOR"],
                   version=ctx.info["GL_VERSION"], max_texture_size=ctx.info["GL_MAX_TEXTURE_SIZE"])
        ctx.release()
    except UsdRenderError as exc:
        out["error"] = str(exc)
    return out


def collect() -> dict:
    import OpenImageIO as oiio
    import PyOpenColorIO as ocio
    from pxr import Usd

    return {"usdrender": __version__, "python": platform.python_version(),
            "usd": ".".join(str(v) for v in Usd.GetVersion()), "opencolorio": ocio.__version__,
            "openimageio": oiio.__version__, "colour": _colour(), "gl": _gl()}


def report(as_json: bool = False) -> bool:
    """Print what was found; False when the colour set-up or GL is unusable."""
    from rich.console import Console

    from usdrender.gpu.egl_devices import describe

    info = collect()
    colour, gl = info["colour"], info["gl"]
    ok = "error" not in colour and "error" not in gl
    if as_json:
        print(json.dumps({**info, "ok": ok}, indent=2))
        return ok
    rows = [("usdrender", info["usdrender"]), ("python", info["python"]), ("USD", info["usd"]),
            ("OpenColorIO", info["opencolorio"]), ("OpenImageIO", info["openimageio"])]
    if "error" in colour:
        rows.append(("OCIO config", f"ERROR: {colour['error']}"))
    else:
        rows += [("OCIO config", f"{colour['config_name']} ({colour['config']})"),
                 ("OCIO display / view", f"{colour['display']} / {colour['view']}"),
                 ("working space", colour["working_space"])]
        rows += [(f"  {display}", ", ".join(views)) for display, views in colour["displays"].items()]
    rows.append(("GL renderer", gl.get("renderer") or f"ERROR: {gl.get('error')}"))
    if "max_texture_size" in gl:
        rows.append(("GL max texture size", str(gl["max_texture_size"])))
    devices = [describe(d) for d in gl["egl_devices"]] or [gl["egl_devices_problem"] or "none"]
    rows += [("EGL devices" if i == 0 else "", line) for i, line in enumerate(devices)]
    table = Table(title="usdrender doctor", show_header=False)
    for key, value in rows:
        table.add_row(key, value)
    Console().print(table)
    if not ok:
        log.console.print("[red]doctor found problems[/red]")
    return ok
