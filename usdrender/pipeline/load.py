"""Loading a pipeline file: built-in names, inheritance (``extends``), ``--set`` overrides and
``--res``, then validation."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from usdrender.errors import InputError
from usdrender.passes import REGISTRY, load_plugins
from usdrender.pipeline.inherit import item_name, resolve_extends
from usdrender.pipeline.model import Pipeline
from usdrender.pipeline.schema import PipelineFile
from usdrender.pipeline.source import Located
from usdrender.pipeline.validate import validate
from usdrender.resources import builtin_pipelines, pipeline_dir
from usdrender.yaml_safe import parse_value


def resolve_pipeline_path(name: str | None, relative_to: Path | None = None) -> Path:
    """A file path (relative to ``relative_to`` when given and found there), or the name of a
    built-in pipeline."""
    builtin = pipeline_dir()
    if name is None:
        return builtin / "default.yaml"
    path = Path(name)
    if relative_to is not None and not path.is_absolute() and (relative_to / path).is_file():
        return relative_to / path
    if path.is_file():
        return path
    candidate = builtin / (name if name.endswith((".yaml", ".yml")) else f"{name}.yaml")
    if candidate.is_file() and not path.is_absolute():  # default, examples/vignette
        return candidate
    for there in ([relative_to / path] if relative_to is not None else []) + [path]:
        if there.exists():  # a FIFO, a folder: reading it says which, without waiting on it
            return there
    raise InputError(f"{name}: no such pipeline file (built-in pipelines: "
                     f"{', '.join(builtin_pipelines())})")


def load_pipeline(name: str | None, overrides: list[str] = (), resolution: str | None = None) -> Pipeline:
    load_plugins(entry_points_too=False)
    doc = Located.load(resolve_pipeline_path(name))
    doc = resolve_extends(doc, resolve_pipeline_path)
    for text in overrides:
        keys, value = _parse_override(text)
        doc.overrides[_apply_override(doc.data, keys, value, text)] = f"--set {text}"
    if resolution is not None:
        doc.data["resolution"] = resolution
        doc.overrides[("resolution",)] = f"--res {resolution}"
    return validate(doc)


def _parse_override(text: str) -> tuple[list[str], Any]:
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise InputError(f"--set {text}: expected KEY=VALUE such as lighting.shading_model=blinn_phong")
    parsed = parse_value(value, f"--set {text}") if value.strip() else ""
    return key.strip().split("."), parsed


def _required_hint(passes: list, names: list, type_name: str) -> str:
    """Where the settings of a pass the pipeline adds for others (shadow maps) are set."""
    hosts = []
    for item, name in zip(passes, names, strict=True):
        kind = item.get("type") if isinstance(item, dict) and "type" in item else name
        key = getattr(REGISTRY.get(kind), "required_keys", {}).get(type_name)
        if key:
            hosts.append(f"{name}.{key}.*")
    return f"; the pipeline adds it for other passes: set {' or '.join(hosts)}" if hosts else ""


def _apply_override(raw: dict, keys: list[str], value: Any, text: str) -> tuple:
    """Write one --set into the document; returns the document path it touched."""
    passes = raw.get("passes") if isinstance(raw.get("passes"), list) else []
    names = [item_name(p) for p in passes]
    if keys[0] in names:
        if len(keys) < 2:
            raise InputError(f"--set {text}: expected PASS.KEY=VALUE")
        index = names.index(keys[0])
        item = passes[index]
        if "type" in item:
            target, path, type_name = item, ("passes", index), item["type"]
        else:
            (type_name, params), = item.items()
            item[type_name] = target = dict(params or {})
            path = ("passes", index, type_name)
        cls = REGISTRY.get(type_name)
        keys = [keys[0], *(cls.param_path(target, keys[1]) if cls else (keys[1],)), *keys[2:]]
        for key in keys[1:-1]:
            if not isinstance(target.get(key), dict):
                target[key] = {}
            target = target[key]
        target[keys[-1]] = value
        return path + tuple(keys[1:])
    if keys[0] in REGISTRY:
        raise InputError(f"--set {text}: pass {keys[0]!r} is not in this pipeline "
                         f"(passes: {', '.join(str(n) for n in names)})"
                         + _required_hint(passes, names, keys[0]))
    if keys[0] not in PipelineFile.model_fields:
        raise InputError(f"--set {text}: {keys[0]!r} is neither a pass of this pipeline "
                         f"({', '.join(str(n) for n in names)}) nor a setting "
                         f"({', '.join(PipelineFile.model_fields)})")
    target = raw
    for key in keys[:-1]:
        if not isinstance(target.get(key), dict):
            target[key] = {}
        target = target[key]
    target[keys[-1]] = value
    return tuple(keys)


