"""YAML that cannot hurt: the one loader for pipeline files, thresholds files and --set values.

Limits, all checked while the document is composed, before anything is built from it:
- at most MAX_BYTES bytes, decoded as UTF-8 (a BOM is allowed);
- at most MAX_DEPTH levels of nesting, counted with aliases expanded;
- at most MAX_NODES nodes with every alias expanded (aliases are allowed: `&shading` on one
  pass's keys and `<<: *shading` on another's is handy; a "billion laughs" is not), and no
  alias that refers to the node it is inside;
- no key twice in one mapping (PyYAML keeps the last one silently).

``read_limited`` is how every file a user names is read (these, and GLSL passes' shaders):
regular files only, never more than the limit read.

This module imports only PyYAML, so the CLI can check a pipeline before USD, OpenGL, OCIO or
OIIO are imported."""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

import yaml
from yaml.composer import Composer
from yaml.events import AliasEvent

from usdrender.errors import InputError

MAX_BYTES = 1 << 20  # a pipeline is a few KiB; a thresholds file rarely more than a few dozen
MAX_DEPTH = 64
MAX_NODES = 100_000
# A GLSL file of a user's pass, and each file it includes (the largest of shaders/ is 6 KiB);
# here, beside the reader, so that validating a pipeline checks it without importing GL.
MAX_SHADER_BYTES = 1 << 20


class UnreadableFile(InputError):
    """A file that is not read: missing, not a regular file, over its size limit. ``reason``
    is the message without the path, for callers that name the file their own way."""

    def __init__(self, path: Path | str, reason: str):
        super().__init__(f"{path}: {reason}")
        self.path, self.reason = str(path), reason


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _os_reason(exc: OSError) -> str:
    if isinstance(exc, FileNotFoundError):
        return "no such file"
    if isinstance(exc, IsADirectoryError):
        return "a folder, not a file"
    if isinstance(exc, PermissionError):
        return "permission denied"
    return (exc.strerror or str(exc)).lower()


# non-blocking: opening a FIFO for reading would otherwise wait for a writer, uninterruptibly
_OPEN_FLAGS = (os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
               | getattr(os, "O_BINARY", 0))


def read_limited(path: Path | str, limit: int, what: str = "files") -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them. A FIFO, a device, a
    socket or a folder is refused before anything is read, and at most ``limit`` + 1 bytes are
    read, so /dev/zero or a file that grows while it is read cannot fill memory."""
    try:
        fd = os.open(path, _OPEN_FLAGS)
    except OSError as exc:
        raise UnreadableFile(path, _os_reason(exc)) from None
    try:
        info = os.fstat(fd)  # of what was opened: the name may have pointed elsewhere before
        if not stat.S_ISREG(info.st_mode):
            kind = _kind(info.st_mode)
            raise UnreadableFile(path, kind if kind == "not a regular file"
                                 else f"{kind}, not a regular file")
        if info.st_size > limit:
            raise UnreadableFile(path, f"{info.st_size:,} bytes, over the {limit:,}-byte limit "
                                 f"for {what}")
        chunks, total = [], 0
        while total <= limit:
            chunk = os.read(fd, limit + 1 - total)
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
    except OSError as exc:
        raise UnreadableFile(path, _os_reason(exc)) from None
    finally:
        os.close(fd)
    if total > limit:
        raise UnreadableFile(path, f"over the {limit:,}-byte limit for {what}")
    return b"".join(chunks)


class LimitError(yaml.YAMLError):
    """A document over one of this module's limits (or with a key twice: ``kind``)."""

    def __init__(self, message: str, mark: yaml.Mark | None, kind: str = "YAML over a limit"):
        super().__init__(message)
        self.problem, self.problem_mark, self.kind = message, mark, kind


class _Loader(yaml.SafeLoader):
    """SafeLoader whose composer counts expanded nodes and depth and rejects duplicate keys."""

    def __init__(self, stream: str):
        super().__init__(stream)
        self._depth = 0
        self._sizes: dict[int, tuple[int, int]] = {}  # id(node) -> (expanded nodes, height)

    def compose_node(self, parent, index):
        mark = self.peek_event().start_mark
        if self.check_event(AliasEvent):
            target = self.anchors.get(self.peek_event().anchor)
            # the composer registers an anchor before its children: an alias inside the node
            # it names finds it unfinished (no end mark yet), a cycle no walk would leave
            if target is not None and target.end_mark is None:
                raise LimitError(f"alias *{self.peek_event().anchor} refers to a node that "
                                 "contains it", mark, "invalid YAML")
            node = Composer.compose_node(self, parent, index)
        else:
            self._depth += 1
            if self._depth > MAX_DEPTH:
                raise LimitError(f"nested deeper than {MAX_DEPTH} levels", mark)
            try:
                node = Composer.compose_node(self, parent, index)
            finally:
                self._depth -= 1
        size, height = self._sizes.get(id(node), (1, 1))
        if self._depth + height > MAX_DEPTH:
            raise LimitError(f"nested deeper than {MAX_DEPTH} levels with aliases expanded", mark)
        return node

    def _measure(self, node: yaml.Node, children: list[yaml.Node]) -> None:
        """Expanded size and height of a finished container: its children are finished, so
        theirs are known, aliases included (each counts in full wherever it is used)."""
        sizes = [self._sizes.get(id(c), (1, 1)) for c in children]
        total = 1 + sum(s for s, _ in sizes)
        if total > MAX_NODES:
            raise LimitError(f"more than {MAX_NODES:,} values with aliases expanded "
                             "(an alias bomb?)", node.start_mark)
        self._sizes[id(node)] = (total, 1 + max((h for _, h in sizes), default=0))

    def compose_sequence_node(self, anchor):
        node = Composer.compose_sequence_node(self, anchor)
        self._measure(node, node.value)
        return node

    def compose_mapping_node(self, anchor):
        node = Composer.compose_mapping_node(self, anchor)
        seen: dict[Any, yaml.Node] = {}
        for key, _ in node.value:
            if not isinstance(key, yaml.ScalarNode) or key.tag == "tag:yaml.org,2002:merge":
                continue
            value = self.construct_object(key)  # `on` and `true` are one key
            if value in seen:
                first = seen[value].start_mark.line + 1
                raise LimitError(f"duplicate key {key.value!r} (first at line {first})",
                                 key.start_mark, "invalid YAML")
            seen[value] = key
        self._measure(node, [n for pair in node.value for n in pair])
        return node


def _where(source: str, exc: yaml.YAMLError, text: str) -> str:
    if source.startswith("--"):  # a command-line value: one line, no line number
        return source
    mark = getattr(exc, "problem_mark", None)
    if mark is not None:
        return f"{source}:{mark.line + 1}"
    position = getattr(exc, "position", None)  # ReaderError: unacceptable characters
    if isinstance(position, int):
        return f"{source}:{text.count(chr(10), 0, position) + 1}"
    return source


def _problem(exc: yaml.YAMLError) -> str:
    if isinstance(exc, yaml.reader.ReaderError):
        return f"unacceptable character #x{exc.character:04x}" if isinstance(exc.character, int) \
            else str(exc.reason)
    return getattr(exc, "problem", None) or str(exc)


def utf8_text(data: bytes, source: str, bom: bool = False) -> str:
    """``data`` as UTF-8 text (``bom``: a leading BOM is allowed and dropped); otherwise one
    line naming the file, line, column and byte."""
    try:
        return data.decode("utf-8-sig" if bom else "utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise InputError(f"{source}:{line}:{column}: not UTF-8 text (byte 0x{data[exc.start]:02x})"
                         ) from None


def decode(data: bytes, source: str) -> str:
    """UTF-8 text (a BOM is dropped); otherwise one line naming the file, line and byte."""
    if len(data) > MAX_BYTES:
        raise InputError(f"{source}: {len(data):,} bytes, over the {MAX_BYTES:,}-byte limit for "
                         "YAML files")
    return utf8_text(data, source, bom=True)


def load_text(text: str, source: str) -> tuple[Any, yaml.Node | None]:
    """The document and its node tree (for line numbers), within the limits above."""
    if len(text.encode("utf-8", "surrogatepass")) > MAX_BYTES:
        raise InputError(f"{source}: over the {MAX_BYTES:,}-byte limit for YAML")
    loader = None
    try:
        loader = _Loader(text)
        node = loader.get_single_node()
        data = loader.construct_document(node) if node is not None else None
    except yaml.YAMLError as exc:
        kind = getattr(exc, "kind", "invalid YAML")
        raise InputError(f"{_where(source, exc, text)}: {kind} ({_problem(exc)})") from None
    except (ValueError, OverflowError) as exc:  # an impossible date, an int of 5,000 digits
        raise InputError(f"{source}: invalid YAML value ({exc})") from None
    finally:
        if loader is not None:
            loader.dispose()
    return _unshared(data), node


def _unshared(value: Any) -> Any:
    """The document with every alias copied: PyYAML hands the same dict to each use of an
    alias, so a --set on one pass would change every pass that shares it."""
    if isinstance(value, dict):
        return {k: _unshared(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_unshared(v) for v in value]
    return value


def read_yaml(path: Path, what: str) -> tuple[Any, yaml.Node | None]:
    """The document in ``path`` and its node tree; errors name the file and line."""
    source = str(path)
    try:
        data = read_limited(path, MAX_BYTES, "YAML files")
    except UnreadableFile as exc:
        if "limit" in exc.reason:
            raise
        raise InputError(f"{source}: cannot read {what} ({exc.reason})") from None
    return load_text(decode(data, source), source)


def parse_value(text: str, source: str) -> Any:
    """A --set value as YAML (``1.5``, ``[1, 2]``, ``blinn_phong``); text that is not valid
    YAML stays a string, but one over a limit is an error."""
    try:
        return load_text(text, source)[0]
    except InputError as exc:
        if "over a limit" in str(exc) or "limit for YAML" in str(exc):
            raise
        return text  # e.g. a colour space name with a colon
