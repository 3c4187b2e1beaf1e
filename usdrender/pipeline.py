"""The YAML pipeline file: schema (pydantic), line-accurate errors, and --set overrides."""

from __future__ import annotations

import hashlib
import json
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from usdrender.builtin import resolve_pipeline_path
from usdrender.errors import InputError
from usdrender.output.colour import ColourSettings
from usdrender.passes import REGISTRY, RenderPass
from usdrender.yaml_safe import parse_value, read_yaml

MAX_SIDE = 16384  # GL_MAX_TEXTURE_SIZE on llvmpipe and common GPUs


def parse_resolution(value: Any) -> tuple[int, int]:
    if isinstance(value, str):
        parts = value.lower().split("x")
        if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
            raise ValueError(f"expected WIDTHxHEIGHT such as 1920x1080, got {value!r}")
        value = [int(p) for p in parts]
    if not isinstance(value, (list, tuple)) or len(value) != 2 or not all(
            isinstance(v, int) and not isinstance(v, bool) for v in value):
        raise ValueError(f"expected [width, height] or 'WxH', got {value!r}")
    w, h = value
    if not (1 <= w <= MAX_SIDE and 1 <= h <= MAX_SIDE):
        raise ValueError(f"each side must be between 1 and {MAX_SIDE} pixels, got {w}x{h}")
    return int(w), int(h)


class OutputSettings(BaseModel):
    model_config = ConfigDict(extra="forbid")

    exr_precision: str = Field("half", pattern="^(half|float)$")
    compression: str = Field("zip", pattern="^(none|zip|zips|piz|dwaa|dwab|rle)$")


class PipelineFile(BaseModel):
    model_config = ConfigDict(extra="forbid")

    version: int = Field(1, ge=1, le=1)
    resolution: tuple[int, int] = (960, 540)
    ssaa: int = Field(1, ge=1, le=4, description="render every pass at N x and box-filter down")
    passes: list[dict[str, dict[str, Any] | None]] = Field(min_length=1)
    aovs: list[str] = Field(default_factory=lambda: ["depth", "normal", "albedo", "lighting"])
    colour: ColourSettings = Field(default_factory=ColourSettings)
    output: OutputSettings = Field(default_factory=OutputSettings)

    @field_validator("resolution", mode="before")
    @classmethod
    def _resolution(cls, v):
        return parse_resolution(v)

    @model_validator(mode="after")
    def _ssaa_fits(self):
        if max(self.resolution) * self.ssaa > MAX_SIDE:
            raise ValueError(f"ssaa: {self.ssaa} x {max(self.resolution)} pixels exceeds the "
                             f"largest texture side, {MAX_SIDE}")
        return self

    @field_validator("passes")
    @classmethod
    def _one_key(cls, v):
        for i, item in enumerate(v):
            if len(item) != 1:
                raise ValueError(f"passes[{i}] must be a mapping with one pass name, got "
                                 f"{list(item)}")
        return v


class Pipeline:
    """A validated pipeline: settings plus the pass instances in order."""

    def __init__(self, source: str, spec: PipelineFile, passes: list[RenderPass], raw: dict):
        self.source = source
        self.spec = spec
        self.passes = passes
        self.raw = raw

    @property
    def digest(self) -> str:
        canonical = json.dumps(self.raw, sort_keys=True, separators=(",", ":"), default=str)
        return "sha256:" + hashlib.sha256(canonical.encode()).hexdigest()

    def pass_named(self, name: str) -> RenderPass | None:
        return next((p for p in self.passes if p.type_name == name), None)


# ---- locating errors -------------------------------------------------------------------------

def _line_map(node: yaml.Node, path: tuple = (), out: dict | None = None) -> dict:
    """Path tuple (keys and list indices) -> 1-based line, from a composed YAML node tree."""
    out = {} if out is None else out
    out.setdefault(path, node.start_mark.line + 1)
    if isinstance(node, yaml.MappingNode):
        for key, value in node.value:
            out[path + (key.value,)] = key.start_mark.line + 1
            _line_map(value, path + (key.value,), out)
            out[path + (key.value,)] = key.start_mark.line + 1
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _line_map(item, path + (i,), out)
    return out


def _dotted(path: tuple) -> str:
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


class _Where:
    """Formats 'file:line: key: message' for the file, or '--set x=y: message' for overrides."""

    def __init__(self, source: str, lines: dict, overrides: dict[tuple, str]):
        self.source, self.lines, self.overrides = source, lines, overrides

    def error(self, path: tuple, message: str) -> InputError:
        for opath, text in self.overrides.items():
            if path[: len(opath)] == opath or opath[: len(path)] == path:
                return InputError(f"{text}: {message}")
        line = None
        for cut in range(len(path), -1, -1):
            if path[:cut] in self.lines:
                line = self.lines[path[:cut]]
                break
        where = f"{self.source}:{line}" if line else self.source
        key = _dotted(path)
        return InputError(f"{where}: {key}: {message}" if key else f"{where}: {message}")


def _pydantic_message(err: dict) -> str:
    msg = err["msg"]
    if err["type"] == "extra_forbidden":
        return "unknown key"
    if err["type"] == "missing":
        return "required key is missing"
    if "input" in err and err["type"] not in ("value_error",):
        return f"{msg[0].lower()}{msg[1:]} (got {err['input']!r})"
    return msg.removeprefix("Value error, ")


# ---- loading ------------------------------------------------------------------------------------

def _parse_override(text: str) -> tuple[list[str], Any]:
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise InputError(f"--set {text}: expected KEY=VALUE such as lighting.shading_model=blinn_phong")
    parsed = parse_value(value, f"--set {text}") if value.strip() else ""
    return key.strip().split("."), parsed


def load_pipeline(name: str | None, overrides: list[str] = (), resolution: str | None = None) -> Pipeline:
    path = resolve_pipeline_path(name)
    source = str(path)
    raw, node = read_yaml(path, "pipeline")
    if not isinstance(raw, dict):
        raise InputError(f"{source}: a pipeline file is a YAML mapping with at least 'passes'")
    lines = _line_map(node) if node is not None else {}

    override_paths: dict[tuple, str] = {}
    for text_override in overrides:
        keys, value = _parse_override(text_override)
        override_paths[_apply_override(raw, keys, value, text_override)] = f"--set {text_override}"
    if resolution is not None:
        raw["resolution"] = resolution
        override_paths[("resolution",)] = f"--res {resolution}"
    return _validate(raw, source, _Where(source, lines, override_paths))


def _apply_override(raw: dict, keys: list[str], value: Any, text: str) -> tuple:
    """Write one --set into the raw document; returns the document path it touched."""
    passes = raw.get("passes") if isinstance(raw.get("passes"), list) else []
    names = [next(iter(p)) for p in passes if isinstance(p, dict) and len(p) == 1]
    if keys[0] in names:
        if len(keys) != 2:
            raise InputError(f"--set {text}: expected PASS.KEY=VALUE")
        index = names.index(keys[0])
        params = passes[index][keys[0]] or {}
        params[keys[1]] = value
        passes[index][keys[0]] = params
        return ("passes", index, keys[0], keys[1])
    if keys[0] in REGISTRY:
        raise InputError(f"--set {text}: pass {keys[0]!r} is not in this pipeline "
                         f"(passes: {', '.join(names)})")
    if keys[0] not in PipelineFile.model_fields:
        raise InputError(f"--set {text}: {keys[0]!r} is neither a pass of this pipeline "
                         f"({', '.join(names)}) nor a setting "
                         f"({', '.join(PipelineFile.model_fields)})")
    target = raw
    for key in keys[:-1]:
        if not isinstance(target.get(key), dict):
            target[key] = {}
        target = target[key]
    target[keys[-1]] = value
    return tuple(keys)


def _validate(raw: dict, source: str, where: _Where) -> Pipeline:
    try:
        spec = PipelineFile.model_validate(raw)
    except ValidationError as exc:
        err = exc.errors()[0]
        raise where.error(tuple(err["loc"]), _pydantic_message(err)) from None

    passes: list[RenderPass] = []
    seen: set[str] = set()
    for i, item in enumerate(spec.passes):
        (type_name, params), = item.items()
        if type_name not in REGISTRY:
            raise where.error(("passes", i, type_name),
                              f"unknown pass (known passes: {', '.join(sorted(REGISTRY))})")
        if type_name in seen:
            raise where.error(("passes", i, type_name), "pass appears twice")
        seen.add(type_name)
        cls = REGISTRY[type_name]
        try:
            model = cls.Params.model_validate(params or {})
        except ValidationError as exc:
            err = exc.errors()[0]
            loc = ("passes", i, type_name, *err["loc"])
            message = _pydantic_message(err)
            if err["type"] == "extra_forbidden":
                message += f" for pass {type_name} (keys: {', '.join(cls.Params.model_fields) or 'none'})"
            raise where.error(loc, message) from None
        passes.append(cls(model))

    _check_graph(passes, spec, where)
    return Pipeline(source, spec, passes, raw)


def _producers(resource: str) -> list[str]:
    """Registered passes whose outputs, with default parameters, include ``resource``."""
    return sorted(name for name, cls in REGISTRY.items()
                  if resource in [d.name for d in cls(cls.Params()).outputs()])


def _check_graph(passes: list[RenderPass], spec: PipelineFile, where: _Where) -> None:
    """Every input has an earlier producer; every requested AOV has a pass that offers it."""
    produced: dict[str, str] = {}
    for i, p in enumerate(passes):
        for name in p.inputs():
            if name not in produced:
                later = next((q.type_name for q in passes[i + 1:]
                              if name in [d.name for d in q.outputs()]), None)
                makers = _producers(name)
                hint = (f"; pass {later} produces it later, move it before {p.type_name}"
                        if later else "; add a pass that produces it"
                        + (f" ({' or '.join(makers)}) before {p.type_name}" if makers else ""))
                raise where.error(("passes", i, p.type_name),
                                  f"pass {p.type_name} reads {name!r}, which no earlier pass "
                                  f"produces{hint}")
        for desc in p.outputs():
            produced[desc.name] = p.type_name
    offered = {aov for p in passes for aov in p.aovs()}
    for j, aov in enumerate(spec.aovs):
        if aov not in offered:
            raise where.error(("aovs", j), f"no pass in this pipeline writes AOV {aov!r} "
                              f"(available: {', '.join(sorted(offered))})")
