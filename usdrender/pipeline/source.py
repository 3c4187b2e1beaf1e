"""YAML documents that remember where each value came from, so that an error in a pipeline,
in the pipeline it extends or in a --set names the right file, line and key."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import yaml

from usdrender.errors import InputError
from usdrender.yaml_safe import read_yaml  # the one safe loader (limits, duplicate keys, UTF-8)

Path_ = tuple  # a document path: keys and list indices


def line_map(node: yaml.Node, path: Path_ = (), out: dict | None = None) -> dict[Path_, int]:
    """Document path -> 1-based line, from a composed YAML node tree."""
    out = {} if out is None else out
    out.setdefault(path, node.start_mark.line + 1)
    if isinstance(node, yaml.MappingNode):
        for key, value in node.value:
            line_map(value, path + (key.value,), out)
            out[path + (key.value,)] = key.start_mark.line + 1
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            line_map(item, path + (i,), out)
    return out


def dotted(path: Path_) -> str:
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


MAX_REPORTED = 50  # errors listed for one file; a generated file could have thousands


class LocatedError(InputError):
    """One error of a pipeline; ``order`` sorts several: the file's own by line, then those
    of the files it extends, then those of --set."""

    def __init__(self, message: str, order: tuple[int, str, int] = (2, "", 0)):
        super().__init__(message)
        self.order = order


class PipelineErrors(InputError):
    """Every error found in a pipeline, one per line, in the order of the file (exit 2)."""

    def __init__(self, errors: list[InputError]):
        self.errors = sorted(errors, key=lambda e: getattr(e, "order", (2, "", 0)))
        lines = [str(e) for e in self.errors[:MAX_REPORTED]]
        if len(self.errors) > MAX_REPORTED:
            lines.append(f"(and {len(self.errors) - MAX_REPORTED} more errors)")
        super().__init__("\n".join(lines))

    @staticmethod
    def of(exc: InputError) -> list[InputError]:
        return exc.errors if isinstance(exc, PipelineErrors) else [exc]

    @staticmethod
    def raise_if_any(errors: list[InputError]) -> None:
        """One error as itself, several as one PipelineErrors, none: nothing."""
        if len(errors) == 1:
            raise errors[0]
        if errors:
            raise PipelineErrors([e for exc in errors for e in PipelineErrors.of(exc)])


@dataclass
class Located:
    """A YAML mapping and, per document path, the (file, line) it was written at; paths that
    an override wrote map to the override's text instead (``--set x=y``)."""

    data: dict
    where: dict[Path_, tuple[str, int | None]] = field(default_factory=dict)
    overrides: dict[Path_, str] = field(default_factory=dict)
    source: str = ""

    @classmethod
    def load(cls, path: Path, what: str = "pipeline") -> Located:
        data, node = read_yaml(path, what)
        source = str(path)
        if not isinstance(data, dict):
            raise InputError(f"{source}: a pipeline file is a YAML mapping with at least 'passes'")
        lines = line_map(node) if node is not None else {}
        return cls(data, {p: (source, line) for p, line in lines.items()}, {}, source)

    def subtree(self, path: Path_) -> dict[Path_, tuple[str, int | None]]:
        """Locations below ``path``, relative to it."""
        n = len(path)
        return {p[n:]: w for p, w in self.where.items() if p[:n] == path}

    def graft(self, path: Path_, locations: dict[Path_, tuple[str, int | None]]) -> None:
        """Replace the locations under ``path`` by ``locations`` (relative to it)."""
        n = len(path)
        self.where = {p: w for p, w in self.where.items() if p[:n] != path}
        self.where.update({path + p: w for p, w in locations.items()})

    def error(self, path: Path_, message: str) -> LocatedError:
        """One line naming the file, line and key of ``path`` (or the --set that wrote it);
        ``order`` sorts several errors."""
        for opath, text in self.overrides.items():
            if path[: len(opath)] == opath or opath[: len(path)] == path:
                return LocatedError(f"{text}: {message}")
        where = None
        for cut in range(len(path), -1, -1):
            if path[:cut] in self.where:
                where = self.where[path[:cut]]
                break
        source, line = where if where else (self.source, None)
        prefix = f"{source}:{line}" if line else source
        key = dotted(path)
        return LocatedError(f"{prefix}: {key}: {message}" if key else f"{prefix}: {message}",
                            (0, "", line or 0) if source == self.source else (1, source, line or 0))
