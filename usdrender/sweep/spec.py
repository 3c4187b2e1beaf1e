"""What a sweep renders: the variants of a base render request, made from `--vary KEY=V1,V2,...`
(or a sweep file) as the cartesian product of the values, or pairwise with `--zip`. KEY is any
pipeline key (`ssao.radius`, `tonemap.operator`, `vignette.strength`, `colour.view`), or `camera`,
`time`, `res`, `complexity`, or `variant:/Prim:set` (a USD variant selection). Every variant is checked as a
render would check it before anything is rendered, and named by its values."""

from __future__ import annotations

import dataclasses
import itertools
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from usdrender.errors import InputError

CONFIRM_ABOVE = 100  # more variants than this need --yes
MAX_VARIANTS = 10_000  # and more than this are refused
SPECIAL = ("camera", "time", "res", "complexity")
_UNSAFE = re.compile(r"[^A-Za-z0-9._=+-]+")


@dataclass(frozen=True)
class Axis:
    key: str
    values: tuple[Any, ...]
    texts: tuple[str, ...]  # as written, for names and labels


@dataclass
class Variant:
    name: str  # its folder
    params: dict[str, Any]  # key -> value
    labels: dict[str, str]  # key -> value as written
    request: Any = None  # the RenderRequest it renders
    prepared: Any = None


def split_values(text: str) -> list[str]:
    """V1,V2,... split on the commas outside brackets and quotes ([1, 2],[3, 4] is two)."""
    out, depth, quote, current = [], 0, None, []
    for ch in text:
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[{(":
            depth += 1
        elif ch in "]})":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append("".join(current).strip())
            current = []
            continue
        current.append(ch)
    out.append("".join(current).strip())
    return out


def parse_vary(text: str) -> Axis:
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not key or not values.strip():
        raise InputError(f"--vary {text}: expected KEY=V1,V2,... such as ssao.radius=0.25,0.5,1")
    texts = tuple(split_values(values))
    if any(not t for t in texts):
        raise InputError(f"--vary {text}: an empty value")
    return Axis(key, tuple(_value(key, t) for t in texts), texts)


def _value(key: str, text: str) -> Any:
    if key in SPECIAL or key.startswith("variant:"):
        return text
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def load_sweep_file(path: str) -> dict:
    """`--sweep FILE.yaml`: {vary: {KEY: [V1, V2]}, zip: bool, baseline: NAME, sheet: [AOVs]}."""
    from usdrender.pipeline.source import read_yaml

    data, _ = read_yaml(Path(path), "sweep file")
    if not isinstance(data, dict) or not isinstance(data.get("vary"), dict) or not data["vary"]:
        raise InputError(f"{path}: a sweep file is a mapping with `vary: {{KEY: [V1, V2, ...]}}`")
    unknown = set(data) - {"vary", "zip", "baseline", "sheet"}
    if unknown:
        raise InputError(f"{path}: {sorted(unknown)[0]}: unknown key (keys: vary, zip, baseline, sheet)")
    axes = []
    for key, values in data["vary"].items():
        values = values if isinstance(values, list) else [values]
        if not values:
            raise InputError(f"{path}: vary.{key}: no values")
        texts = tuple(v if isinstance(v, str) else yaml.safe_dump(v, default_flow_style=True).strip()
                      .removesuffix("\n...").strip() for v in values)
        axes.append(Axis(str(key), tuple(values), texts))
    sheet = data.get("sheet")
    return {"axes": axes, "zip": bool(data.get("zip", False)), "baseline": data.get("baseline"),
            "sheet": [str(s) for s in sheet] if isinstance(sheet, list) else sheet}


def combinations(axes: list[Axis], zipped: bool) -> list[list[tuple[Axis, int]]]:
    if zipped:
        lengths = {len(a.values) for a in axes}
        if len(lengths) > 1:
            raise InputError("--zip: every --vary needs the same number of values (got "
                             f"{', '.join(f'{a.key}: {len(a.values)}' for a in axes)})")
        return [[(a, i) for a in axes] for i in range(lengths.pop())]
    return [list(c) for c in itertools.product(*[[(a, i) for i in range(len(a.values))] for a in axes])]


def folder_name(labels: dict[str, str], taken: set[str]) -> str:
    """key=value pairs joined by __, with unsafe characters replaced; unique in ``taken``."""
    base = "__".join(f"{k}={v}" for k, v in labels.items())
    base = _UNSAFE.sub("-", base).strip("-.") or "variant"
    base = base[:150]
    name, n = base, 2
    while name.lower() in taken:
        name, n = f"{base}-{n}", n + 1
    taken.add(name.lower())
    return name


def variant_request(base, params: dict[str, Any], labels: dict[str, str], outdir: Path):
    """The base request with a variant's values: pipeline keys as --set, the others as flags."""
    changes: dict[str, Any] = {"overrides": list(base.overrides), "variants": list(base.variants),
                               "outdir": str(outdir)}
    for key, value in params.items():
        if key == "camera":
            changes["camera"] = str(value)
        elif key == "res":
            changes["resolution"] = str(value)
        elif key == "complexity":
            changes["complexity"] = str(value)
        elif key == "time":
            try:
                changes["time"] = float(value)
            except ValueError:
                raise InputError(f"time={value}: not a number") from None
        elif key.startswith("variant:"):
            target = key.removeprefix("variant:")
            changes["variants"] = [v for v in changes["variants"]
                                   if not v.startswith(target + "=")] + [f"{target}={value}"]
        else:
            changes["overrides"].append(f"{key}={labels[key]}")
    return dataclasses.replace(base, **changes)


def make_variants(base, axes: list[Axis], zipped: bool, confirmed: bool) -> list[Variant]:
    """Every variant, checked as a render would check it (exit 2 naming the variant and key)."""
    from usdrender.prepare import prepare

    if not axes:
        raise InputError("sweep: nothing varies; give --vary KEY=V1,V2,... or --sweep FILE.yaml")
    keys = [a.key for a in axes]
    if len(set(keys)) != len(keys):
        raise InputError(f"--vary {next(k for k in keys if keys.count(k) > 1)}: given twice")
    combos = combinations(axes, zipped)
    if len(combos) > MAX_VARIANTS:
        raise InputError(f"sweep: {len(combos):,} variants, more than the limit of {MAX_VARIANTS:,}")
    if len(combos) > CONFIRM_ABOVE and not confirmed:
        raise InputError(f"sweep: {len(combos):,} variants; pass --yes to render more than "
                         f"{CONFIRM_ABOVE}")
    taken: set[str] = set()
    variants = []
    for combo in combos:
        params = {a.key: a.values[i] for a, i in combo}
        labels = {a.key: a.texts[i] for a, i in combo}
        variant = Variant(folder_name(labels, taken), params, labels)
        described = ", ".join(f"{k}={v}" for k, v in labels.items())
        try:
            variant.request = variant_request(base, params, labels, Path(base.outdir) / variant.name)
            variant.prepared = prepare(variant.request)
        except InputError as exc:
            raise InputError(f"variant {described}: {exc}") from None
        variants.append(variant)
    return variants
