"""Pipeline inheritance: ``extends`` a built-in pipeline or a file, then edits its passes by
instance name (``remove``, ``override``, ``insert_before``, ``insert_after``) and replaces or
merges its settings. Every value keeps the file and line it was written at."""

from __future__ import annotations

import copy
from pathlib import Path

from usdrender.errors import InputError
from usdrender.pipeline.source import Located, PipelineErrors

EDIT_KEYS = ("remove", "override", "insert_before", "insert_after")
MERGED_SECTIONS = ("colour", "output")  # mappings merged key by key; other settings replace
MAX_DEPTH = 32  # pipelines in one extends chain, the first and the last included


def item_name(item) -> str | None:
    """The instance name of one ``passes`` entry: ``{name: ..., type: ...}`` or ``{type: {}}``."""
    if not isinstance(item, dict):
        return None
    if "type" in item:
        return item.get("name") or item.get("type")
    return next(iter(item)) if len(item) == 1 else None


def _params_path(item) -> tuple:
    """Where an entry's parameters sit inside it: the entry itself, or under its type key."""
    return () if "type" in item else (next(iter(item)),)


def resolve_extends(doc: Located, resolve_path, chain: tuple[Path, ...] = ()) -> Located:
    """``doc`` with its ``extends`` chain applied (``resolve_path(name, relative_to)`` finds a
    built-in pipeline or a file). ``chain``: the files extending this one, outermost first."""
    if "extends" not in doc.data:
        for key in EDIT_KEYS:
            if key in doc.data:
                raise doc.error((key,), "only a pipeline that extends another can edit passes "
                                "(add `extends: default`)")
        return doc
    target = doc.data["extends"]
    if not isinstance(target, str) or not target:
        raise doc.error(("extends",), "expected the name of a built-in pipeline or a file")
    path = resolve_path(target, Path(doc.source).parent)
    chain = (*chain, Path(doc.source).resolve())
    if path.resolve() in chain:
        loop = [p.name for p in chain[chain.index(path.resolve()):]] + [path.name]
        raise doc.error(("extends",), f"{target}: pipelines extend each other in a cycle "
                        f"({' extends '.join(loop)})")
    if len(chain) >= MAX_DEPTH:
        raise doc.error(("extends",), f"{target}: more than {MAX_DEPTH} pipelines extend one "
                        f"another from {chain[0].name}; at most {MAX_DEPTH} may")
    return _apply(resolve_extends(Located.load(path), resolve_path, chain), doc)


def _apply(base: Located, child: Located) -> Located:
    if "passes" in child.data:
        raise child.error(("passes",), "a pipeline that extends another edits its passes with "
                          f"{', '.join(EDIT_KEYS)}")
    out = Located(copy.deepcopy(base.data), dict(base.where), {}, child.source)
    entries = [(item, base.subtree(("passes", i))) for i, item in enumerate(base.data["passes"])]
    entries = _edit_passes(entries, child)
    out.data["passes"] = [item for item, _ in entries]
    out.graft(("passes",), {})
    out.where[("passes",)] = base.where.get(("passes",), (base.source, None))
    for i, (_, where) in enumerate(entries):
        out.graft(("passes", i), where)
    for key, value in child.data.items():
        if key == "extends" or key in EDIT_KEYS:
            continue
        if key in MERGED_SECTIONS and isinstance(value, dict) and isinstance(out.data.get(key), dict):
            out.data[key] = {**out.data[key], **value}
            for sub in value:
                out.graft((key, sub), child.subtree((key, sub)))
        else:
            out.data[key] = copy.deepcopy(value)
            out.graft((key,), child.subtree((key,)))
    return out


def _names(entries) -> list[str]:
    return [item_name(item) for item, _ in entries]


def _find(entries, name, child: Located, path: tuple) -> int:
    names = _names(entries)
    if not isinstance(name, str) or name not in names:
        raise child.error(path, f"no pass instance named {name!r} in the pipeline it extends "
                          f"(instances: {', '.join(str(n) for n in names)})")
    return names.index(name)


def _edit_passes(entries: list, child: Located) -> list:
    """``entries`` edited by the child's remove, override, insert_before and insert_after;
    every misnamed instance is reported at once (PipelineErrors)."""
    data = child.data
    errors: list[InputError] = []

    def find(name, path: tuple) -> int | None:
        try:
            return _find(entries, name, child, path)
        except InputError as exc:
            errors.append(exc)
            return None

    edits = {}
    for key in EDIT_KEYS:
        expected = list if key == "remove" else dict
        if key in data and not isinstance(data[key], expected):
            errors.append(child.error((key,), "expected a list of instance names" if key == "remove"
                                      else "expected a mapping from instance names to "
                                      + ("parameters" if key == "override" else "lists of passes")))
        else:
            edits[key] = data.get(key) or expected()
    for j, name in enumerate(edits.get("remove", [])):
        if (i := find(name, ("remove", j))) is not None:
            del entries[i]
    for name, params in edits.get("override", {}).items():
        i = find(name, ("override", name))
        if i is None:
            continue
        if not isinstance(params, dict):
            errors.append(child.error(("override", name), "expected a mapping of parameters"))
            continue
        item, where = entries[i]
        item = copy.deepcopy(item)
        inner = _params_path(item)
        target = item if not inner else (item.get(inner[0]) or {})
        for key, value in params.items():
            if key == "inputs" and isinstance(value, dict):
                # a port is wired once: in inputs, or by a key of its name in the base
                for port in value:
                    target.pop(port, None)
                wired = target.get("inputs") if isinstance(target.get("inputs"), dict) else {}
                target["inputs"] = {**wired, **value}
            else:
                if isinstance(target.get("inputs"), dict):
                    target["inputs"].pop(key, None)
                target[key] = copy.deepcopy(value)
        if inner:
            item[inner[0]] = target
        where = dict(where)
        for path, w in child.subtree(("override", name)).items():
            if path:
                where[inner + path] = w
        entries[i] = (item, where)
    for key, offset in (("insert_before", 0), ("insert_after", 1)):
        for name, items in edits.get(key, {}).items():
            i = find(name, (key, name))
            if i is None:
                continue
            if not isinstance(items, list):
                items = [items]
            new = [(copy.deepcopy(item), child.subtree((key, name, j) if isinstance(
                data[key][name], list) else (key, name))) for j, item in enumerate(items)]
            entries[i + offset:i + offset] = new
    PipelineErrors.raise_if_any(errors)
    taken = _names(entries)
    for name in taken:
        if name is not None and taken.count(name) > 1:
            raise InputError(f"{child.source}: pass instance {name!r} appears twice after the "
                             "edits; give the new one a `name:`")
    return entries
