"""Render passes, one module each. Importing this package registers every built-in pass,
then plugin passes: modules in the folders of $USDRENDER_PASS_PATH (os.pathsep-separated) and
the ``usdrender.passes`` entry points of installed packages. A pass is a RenderPass subclass
with a ``type_name``; defining it registers it."""

import importlib
import importlib.util
import os
import pkgutil
import sys
from importlib.metadata import entry_points
from pathlib import Path

from usdrender.errors import InputError
from usdrender.passes.base import REGISTRY, RenderPass

PASS_PATH = "USDRENDER_PASS_PATH"

for _module in pkgutil.iter_modules(__path__):
    if _module.name != "base":
        importlib.import_module(f"{__name__}.{_module.name}")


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


def load_plugins() -> None:
    """Import plugin passes (idempotent: each file and entry point once per process)."""
    for folder in filter(None, os.environ.get(PASS_PATH, "").split(os.pathsep)):
        for path in sorted(Path(folder).glob("*.py")):
            _load_file(path)
    for ep in entry_points(group="usdrender.passes"):
        try:
            ep.load()
        except Exception as exc:
            raise InputError(f"pass plugin {ep.value}: cannot load ({type(exc).__name__}: {exc})") from None


__all__ = ["REGISTRY", "RenderPass", "load_plugins"]
