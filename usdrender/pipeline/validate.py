"""Validation of a loaded pipeline document: schema, pass types and parameters, instance names,
port wiring and requested AOVs, each error naming file, line and key."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from usdrender.errors import InputError
from usdrender.framegraph.wiring import WiringError, in_family
from usdrender.passes import REGISTRY, load_plugins
from usdrender.pipeline.model import PassSpec, Pipeline
from usdrender.pipeline.schema import PipelineFile
from usdrender.pipeline.source import Located, PipelineErrors

INSTANCE_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
RESERVED_AOVS = ("beauty", "display")  # what the writer always writes: beauty.exr, beauty.png


def _known_keys(where: tuple) -> str:
    """" (keys: ...)" of the settings model at ``where`` in a pipeline file, for an unknown key."""
    model = PipelineFile
    for key in where:
        field = model.model_fields.get(key) if isinstance(key, str) else None
        annotation = getattr(field, "annotation", None)
        if not (isinstance(annotation, type) and hasattr(annotation, "model_fields")):
            return ""
        model = annotation
    return f" (keys: {', '.join(model.model_fields)})"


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
    """The validated pipeline, or every error of the file at once (PipelineErrors, one per
    line): the settings', each pass's, and then, when every pass is valid, the wiring's (which
    stops at its first) and the AOVs'."""
    errors: list[InputError] = []
    passes_listed = isinstance(doc.data.get("passes"), list)
    try:
        spec = PipelineFile.model_validate(doc.data)
    except ValidationError as exc:
        spec = None
        for err in exc.errors():
            loc = tuple(err["loc"])
            if passes_listed and loc[:1] == ("passes",) and len(loc) > 1:
                continue  # each pass is checked below, with its type's own message
            message = pydantic_message(err)
            if err["type"] == "extra_forbidden":
                message += _known_keys(loc[:-1])
            errors.append(doc.error(loc, message))
    passes: list[PassSpec] = []
    for i, item in enumerate(doc.data["passes"] if passes_listed else []):
        try:
            passes.append(_pass_spec(i, item, doc))
        except InputError as exc:
            errors.extend(PipelineErrors.of(exc))
    seen: set[str] = set()
    for p in passes:
        if p.name in seen:
            hint = (" (a second pass of one type needs its own name: "
                    f"`- {{name: {p.name}_2, type: {p.type_name}, ...}}`)")
            errors.append(doc.error(p.location, f"pass instance {p.name!r} appears twice{hint}"))
        seen.add(p.name)
    PipelineErrors.raise_if_any(errors)
    pipeline = Pipeline(doc.source, spec, passes, doc.data, doc.error)
    try:
        wiring = pipeline.validated_wiring
    except WiringError as exc:
        for each in [exc, *exc.others]:
            # an added pass is not in the file: the error is the pass's after it that needed it
            at = next(p for p in pipeline.passes[each.index:] if not p.added)
            errors.append(doc.error(at.location, str(each)))
        # what the unbound passes would offer is unknown: the AOVs are checked once they wire
        PipelineErrors.raise_if_any(errors)
    errors += _taken_aov_names(doc, pipeline, wiring)
    offered = wiring.offered(spec.aovs)
    if doc.where.get(("aovs",), (doc.source,))[0] != doc.source and ("aovs",) not in doc.overrides:
        # inherited from the pipeline this one extends: drop what its edits removed
        spec.aovs = [a for a in spec.aovs if a in offered]
        doc.data["aovs"] = list(spec.aovs)
    for j, aov in enumerate(spec.aovs):
        if aov.endswith("*"):
            errors.append(doc.error(("aovs", j), f"AOV {aov!r} stands for AOVs named per scene: ask "
                                    f"for each by name ({aov[:-1]}NAME)"))
        elif aov not in offered:
            errors.append(doc.error(("aovs", j), f"no pass in this pipeline writes AOV {aov!r} "
                                    f"(available: {', '.join(sorted(offered, key=str.lower))})"))
    PipelineErrors.raise_if_any(errors)
    return pipeline


def _taken_aov_names(doc: Located, pipeline: Pipeline, wiring) -> list[InputError]:
    """An AOV the pipeline names (a glsl pass's aov.name) must not be one another pass offers
    or the writer reserves: it would replace that image silently (the last owner wins)."""
    errors: list[InputError] = []
    owners: dict[str, list] = {}
    for node in wiring.nodes:
        for name in node.aovs:
            owners.setdefault(name, []).append(node)
    for node in wiring.nodes:
        key = type(node.instance).aov_name_key
        if key is None:
            continue
        for name in node.aovs:
            # another user-named one clashes only once, at the later of the two
            others = [n for n in owners[name] if n is not node and (
                type(n.instance).aov_name_key is None or n.index < node.index)]
            # a family's names (lightgroup_key of lightgroup_*) are taken too
            others += [n for n in wiring.nodes if n is not node and any(in_family(name, o) for o in n.aovs)]
            if name not in RESERVED_AOVS and not others:
                continue
            taken = sorted({n for n, nodes in owners.items() if nodes != [node]}
                           | set(RESERVED_AOVS))
            by = (f"pass {others[0].name}" if others else
                  "the writer (beauty.exr and beauty.png)")
            errors.append(doc.error(pipeline.passes[node.index].location + key,
                                    f"AOV {name!r} is taken by {by}; name it otherwise (taken: "
                                    f"{', '.join(taken)})"))
    return errors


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
        errors = []
        for err in exc.errors():
            message = pydantic_message(err)
            if err["type"] == "extra_forbidden":
                keys = [*cls.Params.model_fields, *ports, "inputs"]
                message += f" for pass {type_name} (keys: {', '.join(keys)})"
            errors.append(doc.error(location + tuple(err["loc"]), message))
        PipelineErrors.raise_if_any(errors)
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
