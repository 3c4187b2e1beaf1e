"""The YAML pipeline: inheritance (``extends``), --set overrides, validation whose errors name
file, line and key, and port wiring. Pure data: importable and usable without GL or USD; the
graph (usdrender/graph.py) makes per-context pass instances from it."""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from usdrender.errors import InputError
from usdrender.passes import REGISTRY, RenderPass, load_plugins
from usdrender.passes.base import PassParams, SceneFeatures
from usdrender.pipeline.inherit import item_name, resolve_extends
from usdrender.pipeline.schema import MAX_SIDE, PipelineFile, parse_resolution
from usdrender.pipeline.source import Located
from usdrender.pipeline.wiring import Wiring, WiringError, wire
from usdrender.resources import builtin_pipelines, pipeline_dir
from usdrender.yaml_safe import parse_value

__all__ = ["MAX_SIDE", "PassSpec", "Pipeline", "PipelineFile", "load_pipeline", "parse_resolution",
           "resolve_pipeline_path"]

INSTANCE_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass
class PassSpec:
    """One validated pass instance: pure data, made into a GL pass by the graph."""

    name: str
    type_name: str
    params: PassParams
    inputs: dict[str, str] = field(default_factory=dict)  # ports the YAML wires explicitly
    location: tuple = ()  # document path of its parameters, for errors
    input_paths: dict[str, tuple] = field(default_factory=dict)

    def instantiate(self) -> RenderPass:
        instance = REGISTRY[self.type_name](self.params.model_copy(), self.name)
        instance.wired = dict(self.inputs)
        return instance


class Pipeline:
    """A validated pipeline: settings plus its pass instances in order."""

    def __init__(self, source: str, spec: PipelineFile, passes: list[PassSpec], raw: dict):
        self.source, self.spec, self.passes, self.raw = source, spec, passes, raw

    @classmethod
    def build(cls, passes: list[RenderPass], aovs: list[str] = (), source: str = "<code>",
              resolution: tuple[int, int] = (960, 540), inputs: list[dict] | None = None) -> Pipeline:
        """A pipeline made in code (benchmarks, tests) from pass instances."""
        raw = {"passes": [{p.type_name: p.params.model_dump()} for p in passes],
               "aovs": list(aovs), "resolution": list(resolution)}
        specs = [PassSpec(p.name, p.type_name, p.params, {**p.wired, **(inputs or [{}] * len(passes))[i]})
                 for i, p in enumerate(passes)]
        pipeline = cls(source, PipelineFile.model_validate(raw), specs, raw)
        pipeline.wire()  # raises WiringError on a broken chain
        return pipeline

    @property
    def digest(self) -> str:
        canonical = json.dumps(self.raw, sort_keys=True, separators=(",", ":"), default=str)
        return "sha256:" + hashlib.sha256(canonical.encode()).hexdigest()

    def pass_named(self, name: str) -> PassSpec | None:
        """The instance called ``name``, else the first instance of the pass type ``name``."""
        return next((p for p in self.passes if p.name == name),
                    next((p for p in self.passes if p.type_name == name), None))

    def instances(self) -> list[RenderPass]:
        return [p.instantiate() for p in self.passes]

    def wire(self, features: SceneFeatures | None = None, requested: list[str] | None = None,
             instances: list[RenderPass] | None = None) -> Wiring:
        return wire(instances or self.instances(), [p.inputs for p in self.passes], features,
                    requested)

    @property
    def tone_maps(self) -> bool:
        """True when a pass applies a tone curve (the OCIO view need not tone map again)."""
        return any(getattr(p, "tone_maps", False) for p in self.instances())


# ---- loading ------------------------------------------------------------------------------------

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
                         f"(passes: {', '.join(str(n) for n in names)})")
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


def pydantic_message(err: dict) -> str:
    msg = err["msg"]
    if err["type"] == "extra_forbidden":
        return "unknown key"
    if err["type"] == "missing":
        return "required key is missing"
    if "input" in err and err["type"] not in ("value_error",):
        return f"{msg[0].lower()}{msg[1:]} (got {err['input']!r})"
    return msg.removeprefix("Value error, ")


def validate(doc: Located) -> Pipeline:
    try:
        spec = PipelineFile.model_validate(doc.data)
    except ValidationError as exc:
        err = exc.errors()[0]
        raise doc.error(tuple(err["loc"]), pydantic_message(err)) from None
    passes = [_pass_spec(i, item, doc) for i, item in enumerate(doc.data["passes"])]
    seen: dict[str, int] = {}
    for p in passes:
        if p.name in seen:
            hint = (" (a second pass of one type needs its own name: "
                    f"`- {{name: {p.name}_2, type: {p.type_name}, ...}}`)")
            raise doc.error(p.location, f"pass instance {p.name!r} appears twice{hint}")
        seen[p.name] = 1
    pipeline = Pipeline(doc.source, spec, passes, doc.data)
    try:
        wiring = pipeline.wire()
    except WiringError as exc:
        where = passes[exc.index]
        raise doc.error(where.location, str(exc)) from None
    offered = wiring.offered()
    if doc.where.get(("aovs",), (doc.source,))[0] != doc.source and ("aovs",) not in doc.overrides:
        # inherited from the pipeline this one extends: drop what its edits removed
        spec.aovs = [a for a in spec.aovs if a in offered]
        doc.data["aovs"] = list(spec.aovs)
    for j, aov in enumerate(spec.aovs):
        if aov not in offered:
            raise doc.error(("aovs", j), f"no pass in this pipeline writes AOV {aov!r} "
                            f"(available: {', '.join(sorted(offered))})")
    return pipeline


def _pass_spec(i: int, item: Any, doc: Located) -> PassSpec:
    if not isinstance(item, dict) or not item:
        raise doc.error(("passes", i), "expected {TYPE: {parameters}} or {name: NAME, type: TYPE, ...}")
    if "type" in item:  # named form: {name: ao_wide, type: ssao, radius: 2}
        params = dict(item)
        type_name, location = params.pop("type"), ("passes", i)
        name = params.pop("name", type_name)
        type_path = location + ("type",)
    else:
        if len(item) != 1:
            raise doc.error(("passes", i), f"passes[{i}] must be a mapping with one pass name, got "
                            f"{list(item)}")
        (type_name, params), = item.items()
        name, location = type_name, ("passes", i, type_name)
        type_path = location
        if params is not None and not isinstance(params, dict):
            raise doc.error(location, "expected a mapping of parameters")
        params = dict(params or {})
    if isinstance(type_name, str) and type_name not in REGISTRY:
        load_plugins()  # an installed package's entry point may provide it
    if not isinstance(type_name, str) or type_name not in REGISTRY:
        raise doc.error(type_path, f"unknown pass (known passes: {', '.join(sorted(REGISTRY))})")
    if not isinstance(name, str) or not INSTANCE_NAME.match(name):
        raise doc.error(location + ("name",), f"instance names are letters, digits and _ (got {name!r})")
    cls = REGISTRY[type_name]
    ports = [p.name for p in cls.example().reflect(None).inputs]
    inputs, input_paths = _explicit_inputs(params, ports, cls, location, doc)
    try:
        model = cls.Params.model_validate(params)
    except ValidationError as exc:
        err = exc.errors()[0]
        message = pydantic_message(err)
        if err["type"] == "extra_forbidden":
            keys = [*cls.Params.model_fields, *ports, "inputs"]
            message += f" for pass {type_name} (keys: {', '.join(keys)})"
        raise doc.error(location + tuple(err["loc"]), message) from None
    source = doc.where.get(location, (doc.source, None))[0]
    try:
        model = cls.resolve_files(model, Path(source).parent)
    except ValueError as exc:
        key, _, message = str(exc).partition(": ")
        raise doc.error(location + (key,), message) from None
    return PassSpec(name, type_name, model, inputs, location, input_paths)


def _explicit_inputs(params: dict, ports: list[str], cls, location: tuple, doc: Located):
    """Ports wired in the YAML: ``inputs: {port: ref}``, or a key named after a port (the
    form pipelines had before ports, e.g. ``source: hdr.ssr``)."""
    inputs, paths = {}, {}
    wired = params.pop("inputs", None)
    if wired is not None:
        if not isinstance(wired, dict) or not all(v is None or isinstance(v, str)
                                                  for v in wired.values()):
            raise doc.error(location + ("inputs",), "expected a mapping from port names to "
                            "resources such as lighting.out (null: unwired)")
        for port, ref in wired.items():
            inputs[port], paths[port] = ref, location + ("inputs", port)
    for port in ports:
        if port in params and port not in cls.Params.model_fields:
            ref = params.pop(port)
            if ref is not None and not isinstance(ref, str):
                raise doc.error(location + (port,), f"expected the name of a resource, or null "
                                f"to leave the port unwired (got {ref!r})")
            if port in inputs:
                raise doc.error(location + (port,), f"port {port!r} is wired twice (here and in inputs)")
            inputs[port], paths[port] = ref, location + (port,)
    return inputs, paths
