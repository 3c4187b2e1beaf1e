"""What every registered pass declares, for people and editors: `usdrender passes` (a table,
--json or --markdown, the source of docs/passes.md) and `usdrender schema` (the pipeline file's
JSON Schema). Everything comes from the passes' reflect() and their pydantic models."""

from __future__ import annotations

import json
from typing import Any

from usdrender.passes import REGISTRY, load_plugins
from usdrender.passes.base import PREVIOUS, RenderPass
from usdrender.pipeline.inherit import EDIT_KEYS
from usdrender.pipeline.schema import PipelineFile

_RANGE_KEYS = (("exclusiveMinimum", ">"), ("minimum", ">="), ("exclusiveMaximum", "<"),
               ("maximum", "<="))


def _type_text(schema: dict) -> str:
    if "enum" in schema:
        return " | ".join(str(v) for v in schema["enum"])
    if "anyOf" in schema:
        return " or ".join(_type_text(s) for s in schema["anyOf"])
    kind = schema.get("type", "any")
    if kind == "array" and "prefixItems" in schema:
        return "[" + ", ".join(_type_text(s) for s in schema["prefixItems"]) + "]"
    return {"number": "float", "integer": "int", "boolean": "bool", "string": "str",
            "null": "null"}.get(kind, kind)


def _range_text(schema: dict) -> str:
    return ", ".join(f"{op} {schema[key]:g}" for key, op in _RANGE_KEYS if key in schema)


def parameters(cls: type[RenderPass]) -> list[dict]:
    """One row per parameter; a nested model's keys as ``outer.key`` (lighting.shadows.enable)."""
    schema = cls.Params.model_json_schema()
    defs = schema.get("$defs", {})

    def rows(properties: dict, prefix: str) -> list[dict]:
        out = []
        for name, prop in properties.items():
            ref = prop.get("$ref") or next((s.get("$ref") for s in prop.get("allOf", [])), None)
            if ref:
                out += rows(defs[ref.rsplit("/", 1)[-1]].get("properties", {}), f"{prefix}{name}.")
                continue
            out.append({"name": prefix + name, "type": _type_text(prop),
                        "default": prop.get("default"), "range": _range_text(prop),
                        "description": prop.get("description", "")})
        return out

    return rows(schema.get("properties", {}), "")


def describe(type_name: str) -> dict:
    cls = REGISTRY[type_name]
    refl = cls.example().reflect(None)
    return {
        "type": type_name,
        "summary": cls.summary(),
        "inputs": [{"name": p.name, "default": [("previous pass" if d == PREVIOUS else d)
                                                 for d in p.default],
                    "optional": p.optional, "description": p.description} for p in refl.inputs],
        "outputs": [{"name": o.name, "format": o.format.describe(), "primary": o.primary,
                     "alias": o.alias, "description": o.description} for o in refl.outputs],
        "aovs": [{"name": a.name, "file": a.filename, "channels": list(a.channels),
                  "kind": a.kind, "precision": a.precision, "sources": list(a.sources),
                  "description": a.description} for a in refl.aovs],
        "parameters": parameters(cls),
    }


def is_builtin(type_name: str) -> bool:
    return REGISTRY[type_name].__module__.startswith("usdrender.passes.")


def catalog(builtin_only: bool = False) -> list[dict]:
    load_plugins()
    return [describe(name) for name in sorted(REGISTRY) if is_builtin(name) or not builtin_only]


# ---- markdown ------------------------------------------------------------------------------------

def _cell(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_cell(v) for v in value) + "]"
    return str(value).replace("|", "\\|")


def _table(header: list[str], rows: list[list[Any]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return lines


def aov_table(entries: list[dict] | None = None) -> str:
    """Every AOV a registered pass can write, with the passes that write it."""
    rows: dict[tuple, list] = {}
    for entry in entries or catalog(builtin_only=True):
        for aov in entry["aovs"]:
            precision = {"uint8": "8-bit"}.get(aov["precision"], aov["precision"])
            key = (f"`{aov['file']}`", " ".join(aov["channels"]), precision, aov["kind"])
            rows.setdefault(key, [[], aov["description"]])[0].append(entry["type"])
    body = [[*key, ", ".join(passes), what] for key, (passes, what) in sorted(rows.items())]
    return "\n".join(_table(["file", "channels", "precision", "kind", "passes", "what"], body))


def markdown(builtin_only: bool = False) -> str:
    entries = catalog(builtin_only)
    lines = ["## AOVs", "", aov_table(entries), "", "## Passes", ""]
    for entry in entries:
        lines += [f"### {entry['type']}", "", entry["summary"], ""]
        if entry["inputs"]:
            lines += _table(["input", "default", "optional", "what"],
                            [[f"`{p['name']}`", " or ".join(p["default"]) or "none", p["optional"],
                              p["description"]] for p in entry["inputs"]]) + [""]
        lines += _table(["output", "format", "also called", "what"],
                        [[f"`{o['name']}`" + (" (primary)" if o["primary"] else ""), o["format"],
                          o["alias"] or "", o["description"]] for o in entry["outputs"]]) + [""]
        if entry["parameters"]:
            lines += _table(["parameter", "type", "default", "range", "what"],
                            [[f"`{p['name']}`", p["type"], p["default"], p["range"], p["description"]]
                             for p in entry["parameters"]]) + [""]
    return "\n".join(lines).rstrip() + "\n"


# ---- JSON Schema ---------------------------------------------------------------------------------

def _pass_item_schemas(defs: dict) -> list[dict]:
    items = []
    for type_name in sorted(REGISTRY):
        cls = REGISTRY[type_name]
        params = cls.Params.model_json_schema(ref_template="#/$defs/{model}")
        defs.update(params.pop("$defs", {}))
        ports = [p.name for p in cls.example().reflect(None).inputs]
        props = dict(params.get("properties", {}))
        port_ref = {"type": ["string", "null"],
                    "description": "resource: INSTANCE.PORT, an instance (its primary output), "
                                   "or null for none"}
        for port in ports:
            props.setdefault(port, port_ref)
        props["inputs"] = {"type": "object", "properties": {p: port_ref for p in ports},
                           "additionalProperties": False}
        body = {"type": ["object", "null"], "properties": props, "additionalProperties": False,
                "description": cls.summary()}
        defs[f"pass_{type_name}"] = body
        items.append({"type": "object", "properties": {type_name: {"$ref": f"#/$defs/pass_{type_name}"}},
                      "required": [type_name], "additionalProperties": False})
        named = {"name": {"type": "string", "pattern": "^[A-Za-z_][A-Za-z0-9_]*$"},
                 "type": {"const": type_name}, **props}
        items.append({"type": "object", "properties": named, "required": ["type"],
                      "additionalProperties": False})
    return items


def json_schema() -> dict:
    load_plugins()
    schema = PipelineFile.model_json_schema(ref_template="#/$defs/{model}")
    defs = schema.pop("$defs", {})
    item = {"anyOf": _pass_item_schemas(defs)}
    props = schema["properties"]
    props["passes"] = {"type": "array", "items": item, "minItems": 1,
                       "description": props["passes"].get("description", "")}
    props["resolution"] = {"anyOf": [{"type": "array", "items": {"type": "integer"},
                                      "minItems": 2, "maxItems": 2},
                                     {"type": "string", "pattern": "^[0-9]+x[0-9]+$"}]}
    props["extends"] = {"type": "string", "description": "a built-in pipeline or a file to start from"}
    names = {"type": "string"}
    props[EDIT_KEYS[0]] = {"type": "array", "items": names, "description": "instances to remove"}
    props[EDIT_KEYS[1]] = {"type": "object", "additionalProperties": {"type": "object"},
                           "description": "instance name -> parameters to change"}
    for key in EDIT_KEYS[2:]:
        props[key] = {"type": "object", "additionalProperties": {"type": "array", "items": item},
                      "description": "instance name -> passes to insert " + key.split("_")[1] + " it"}
    schema.pop("required", None)  # a pipeline that extends another has no passes of its own
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": "usdrender pipeline",
            **schema, "$defs": defs}


def schema_text() -> str:
    return json.dumps(json_schema(), indent=2) + "\n"


def print_catalog() -> None:
    """Plain lines that wrap at any terminal width (no tables)."""
    from rich.console import Console

    console = Console()

    def say(text: str) -> None:
        console.print(text, soft_wrap=True, markup=False, highlight=False)

    for entry in catalog():
        console.print(f"[bold]{entry['type']}[/bold]", highlight=False, end="")
        say(f": {entry['summary']}")
        ports = ", ".join(f"{p['name']} ({' or '.join(p['default']) or 'unwired'}"
                          + (", optional)" if p["optional"] else ")") for p in entry["inputs"])
        say(f"  inputs: {ports or 'none'}")
        say("  outputs: " + ", ".join(f"{o['name']} {o['format']}" for o in entry["outputs"]))
        aovs = ", ".join(f"{a['file']} ({' '.join(a['channels'])})" for a in entry["aovs"])
        say(f"  AOVs: {aovs or 'none'}")
        for p in entry["parameters"]:
            limits = f" ({p['range']})" if p["range"] else ""
            say(f"  {p['name']}: {p['type']} = {_cell(p['default'])}{limits}  {p['description']}")
        say("")
