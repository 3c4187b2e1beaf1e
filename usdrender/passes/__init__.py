"""Render passes, one module each. A pass is a RenderPass subclass with a ``type_name``;
defining it registers it. ``load_builtin`` imports the built-in passes (asking for this
package's REGISTRY does too), ``load_plugins`` then the plugin passes: modules in the folders
of $USDRENDER_PASS_PATH (os.pathsep-separated) and the ``usdrender.passes`` entry points of
installed packages. Importing the package alone loads no pass, so the frame graph, which
knows passes only through passes/base.py, can import that without them."""

import importlib
import importlib.util
import os
import pkgutil
import sys
from importlib.metadata import entry_points
from pathlib import Path

from usdrender.errors import InputError

PASS_PATH = "USDRENDER_PASS_PATH"
_builtin_loaded = False


def load_builtin() -> None:
    """Import every built-in pass module once (each registers its passes)."""
    global _builtin_loaded
    if _builtin_loaded:
        return
    _builtin_loaded = True
    for module in pkgutil.iter_modules(__path__):
        if module.name not in ("base", "common"):
            importlib.import_module(f"{__name__}.{module.name}")


def __getattr__(name: str):
    if name in ("REGISTRY", "RenderPass"):
        from usdrender.passes import base

        load_builtin()
        return getattr(base, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _load_file(path: Path) -> None:
    name = f"usdrender_plugin_{path.stem}_{abs(hash(str(path.resolve()))):x}"
    if name in sys.modules:
        return
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # a plugin's own bug or syntax error, named by its file
        del sys.modules[name]
        raise InputError(f"{path}: cannot load pass plugin ({type(exc).__name__}: {exc})") from None


_entry_points_loaded = False


def load_plugins(entry_points_too: bool = True) -> None:
    """Import plugin passes (idempotent: each file and entry point once per process). Scanning
    the installed packages' entry points costs tens of milliseconds, so validation asks for it
    only when a pipeline names a pass type nothing registered yet."""
    global _entry_points_loaded
    load_builtin()
    for folder in filter(None, os.environ.get(PASS_PATH, "").split(os.pathsep)):
        for path in sorted(Path(folder).glob("*.py")):
            _load_file(path)
    if not entry_points_too or _entry_points_loaded:
        return
    _entry_points_loaded = True
    for ep in entry_points(group="usdrender.passes"):
        try:
            ep.load()
        except Exception as exc:
            raise InputError(f"pass plugin {ep.value}: cannot load ({type(exc).__name__}: {exc})") from None


__all__ = ["REGISTRY", "RenderPass", "load_builtin", "load_plugins"]
