"""GLSL from shaders/: `#include "file"` expansion (each file once per stage, so every include
may include what it needs), the storage-buffer binding table injected as defines, compile
errors mapped to file:line, and a per-session cache of linked programs."""

from __future__ import annotations

import os
import re
import time
from pathlib import Path

import moderngl

from usdrender.errors import InputError, UsdRenderError
from usdrender.gpu.binder import BUFFER_BINDINGS, Program
from usdrender.resources import shader_dir
from usdrender.yaml_safe import MAX_SHADER_BYTES, read_limited, utf8_text

_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$')
_ERROR_REF = re.compile(r"\b(\d+):(\d+)\((\d+)\)")


class ShaderError(UsdRenderError):
    """A shader failed to compile or link; the message names the GLSL file and line."""


class UserShaderError(InputError):
    """A user's shader (a glsl pass, a plugin's file) failed: bad input, exit 2."""


def binding_defines() -> str:
    """`#define BINDING_<NAME> <point>` for every storage block of BUFFER_BINDINGS: shaders
    declare `layout(std430, binding = BINDING_LIGHTS)` and Python binds by block name."""
    return "".join(f"#define BINDING_{_snake(name).upper()} {point}\n"
                   for name, point in BUFFER_BINDINGS.items())


def _snake(name: str) -> str:
    return re.sub(r"(?<!^)(?=[A-Z])", "_", name)


# Limits on a user's shader (a glsl pass, a plugin's file) and what it includes, besides
# MAX_SHADER_BYTES per file: bytes per expanded stage, files nested in files
# (docs/security.md#limits).
MAX_STAGE_BYTES = 4 << 20
MAX_INCLUDE_DEPTH = 32

_FILES: dict[tuple[str, int, int, int], list[str]] = {}
_EXPANDED: dict[tuple, tuple[tuple[str, ...], str]] = {}


def _lines(path: Path) -> list[str]:
    """A shader file's lines, read once per version of the file (graphs ask for the same
    sources again and again: the program cache keys on the expanded text). Regular files of
    UTF-8 text of at most MAX_SHADER_BYTES only (a FIFO or /dev/zero is refused before it is
    read); InputError names the file (and the line of a byte that is not UTF-8)."""
    info = os.stat(path)
    key = (str(path), info.st_mtime_ns, info.st_size, info.st_ino)
    if key not in _FILES:
        data = read_limited(path, MAX_SHADER_BYTES, "shader files")
        _FILES[key] = utf8_text(data, str(path)).splitlines()
    return _FILES[key]


class ShaderSource:
    """One expanded GLSL stage and the file table its #line directives refer to. ``root``
    resolves the entry file (a user's shader); includes come from it, then from shaders/.
    ``includes``: generated text replacing included files by name (the scene's MaterialX
    graphs in place of common/material_graphs.glsl)."""

    def __init__(self, name: str, defines: dict[str, object] | None = None,
                 root: Path | None = None, includes: dict[str, str] | None = None):
        self.files: list[str] = []
        self._seen: set[str] = set()
        self._bytes = 0
        self.root = root
        self._includes = includes or {}
        # shaders/ is fixed for the process, so its expansions are kept: a graph asks for the
        # same few sources dozens of times (each include a stat and a realpath). A user's
        # folder is read again each time: its files may change between renders.
        key = None if root is not None else (str(shader_dir()), name, repr(sorted(
            (defines or {}).items())), tuple(sorted(self._includes.items())))
        if key is not None and key in _EXPANDED:
            self.files, self.text = list(_EXPANDED[key][0]), _EXPANDED[key][1]
            return
        body = self._expand(name) or ""
        version, _, rest = body.partition("\n")
        define_lines = "".join(f"#define {k} {v}\n" for k, v in (defines or {}).items())
        # #line 2 0: the line after #version is line 2 of file 0
        self.text = f"{version}\n{binding_defines()}{define_lines}#line 2 0\n{rest}"
        if key is not None:
            _EXPANDED[key] = (tuple(self.files), self.text)

    def _candidates(self, name: str) -> list[tuple[Path, str]]:
        """Where NAME is looked for, in order, with the name errors show for each: the user's
        folder (shown by its path), then shaders/ (shown as shaders/NAME)."""
        local = [(self.root / name, str(self.root / name))] if self.root is not None else []
        return [*local, (shader_dir() / name, name)]

    def _fail(self, message: str) -> Exception:
        """A user's shader's problem is bad input (exit 2); one of shaders/ is our bug."""
        return (UserShaderError if self.root is not None else ShaderError)(message)

    def _read(self, name: str, at: str) -> tuple[list[str], str] | None:
        """NAME's lines and the name errors show for it; None when it is already in the stage
        (the include guard). ``at`` begins every error: the including file and line
        (`a.frag:3: #include "b.glsl"`), or `shader NAME` for the entry file."""
        if name in self._includes:
            key, lines, shown = f"<generated>{name}", self._includes[name].splitlines(), name
        else:
            candidates = self._candidates(name)
            found = [(p, s) for p, s in candidates if os.path.exists(p)]
            if not found:
                looked = ", then ".join(self.shown(s) for _, s in candidates)
                raise self._fail(f"{at}: no such file (looked for {looked})")
            path, shown = found[0]
            key = os.path.realpath(path)  # "a.glsl" and "./a.glsl" are one file
            try:
                lines = _lines(path)
            except InputError as exc:  # not a regular file, too big, not UTF-8
                raise self._fail(f"{at}: {exc}") from None
            except OSError as exc:  # stat failed: a dangling link, a folder we may not enter
                raise self._fail(f"{at}: {path}: {(exc.strerror or str(exc)).lower()}") from None
        if key in self._seen:
            return None
        self._seen.add(key)
        self._bytes += sum(len(line) + 1 for line in lines)
        if self._bytes > MAX_STAGE_BYTES:
            raise self._fail(f"{at}: the files of one shader stage come to over "
                             f"{MAX_STAGE_BYTES:,} bytes, the limit")
        return lines, shown

    def _expand(self, name: str, at: str | None = None, depth: int = 0) -> str | None:
        """The file NAME with its includes expanded; None when the stage has it already."""
        read = self._read(name, at or f"shader {name}")
        if read is None:
            return None
        lines, shown = read
        index = len(self.files)
        self.files.append(shown)
        out = []
        for number, line in enumerate(lines, start=1):
            m = _INCLUDE.match(line)
            if not m:
                out.append(line)
                continue
            where = f"{self.shown(shown)}:{number}: #include \"{m.group(1)}\""
            if depth + 1 >= MAX_INCLUDE_DEPTH:
                raise self._fail(f"{where}: includes nested deeper than {MAX_INCLUDE_DEPTH} files")
            first = len(self.files)
            text = self._expand(m.group(1), where, depth + 1)
            if text is not None:
                out.append(f"#line 1 {first}")
                out.append(text)
            out.append(f"#line {number + 1} {index}")
        return "\n".join(out)

    @staticmethod
    def shown(name: str) -> str:
        return name if Path(name).is_absolute() else f"shaders/{name}"

    def map_errors(self, log: str) -> str:
        def repl(m: re.Match) -> str:
            file_index = int(m.group(1))
            name = self.files[file_index] if file_index < len(self.files) else f"<{file_index}>"
            return f"{self.shown(name)}:{m.group(2)}"

        return _ERROR_REF.sub(repl, log)


def strict_uniforms() -> bool:
    """Unknown uniform names raise (tests set USDRENDER_STRICT_SHADERS=1) or warn once."""
    return os.environ.get("USDRENDER_STRICT_SHADERS", "") not in ("", "0")


def compile_message(log: str, source: ShaderSource | None) -> str:
    """One line from a driver's compile log: the first errors, mapped to file:line."""
    mapped = source.map_errors(log) if source is not None else log
    errors = [" ".join(line.split()) for line in mapped.splitlines() if "error" in line.lower()
              and "failed" not in line.lower()]
    if not errors:
        return " ".join(mapped.split())
    more = f" (and {len(errors) - 3} more)" if len(errors) > 3 else ""
    return "shader compile error: " + "; ".join(errors[:3]) + more


def _error(source: ShaderSource) -> type[Exception]:
    return UserShaderError if source.root is not None else ShaderError


def _link(ctx: moderngl.Context, vs: ShaderSource, fs: ShaderSource | None) -> moderngl.Program:
    try:
        return ctx.program(vertex_shader=vs.text, fragment_shader=fs.text if fs else None)
    except moderngl.Error as exc:
        text = str(exc)
        stage = vs if "vertex" in text.lower()[:80] else fs
        raise _error(stage or vs)(compile_message(text, stage)) from None


class ProgramCache:
    """Linked programs of one context, keyed by their expanded sources: passes and pass
    instances asking for the same shader with the same defines share one program."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self._programs: dict[tuple[str, ...], Program] = {}
        self.compiled = 0
        # (label, milliseconds) of each compile and link, in order: what the driver spent
        # before any draw (llvmpipe compiles each program's fragment code again per state at
        # its first draws: `usdrender bench programs` measures both)
        self.link_ms: list[tuple[str, float]] = []

    def program(self, vertex: str, fragment: str | None = None,
                defines: dict[str, object] | None = None, root: Path | None = None,
                includes: dict[str, str] | None = None) -> Program:
        """``includes``: generated files (ShaderSource); the key is the expanded text, so
        programs built with other generated text are other programs."""
        vs = ShaderSource(vertex, defines, root, includes)
        fs = ShaderSource(fragment, defines, root, includes) if fragment else None
        key = ("program", vs.text, fs.text if fs else "")
        if key not in self._programs:
            label = fragment or vertex
            sources = vs.text + (fs.text if fs else "")
            files = tuple(vs.files) + (tuple(fs.files) if fs else ())
            start = time.perf_counter()
            linked = _link(self.ctx, vs, fs)
            self.link_ms.append((label, (time.perf_counter() - start) * 1000.0))
            self._programs[key] = Program(linked, sources, label, strict_uniforms(), files)
            self._programs[key].link_ms = self.link_ms[-1][1]
            self.compiled += 1
        return self._programs[key]

    def compute(self, name: str, defines: dict[str, object] | None = None,
                root: Path | None = None) -> Program:
        src = ShaderSource(name, defines, root)
        key = ("compute", src.text)
        if key not in self._programs:
            start = time.perf_counter()
            try:
                shader = self.ctx.compute_shader(src.text)
            except moderngl.Error as exc:
                raise _error(src)(compile_message(str(exc), src)) from None
            self.link_ms.append((name, (time.perf_counter() - start) * 1000.0))
            self._programs[key] = Program(shader, src.text, name, strict_uniforms(), tuple(src.files))
            self.compiled += 1
        return self._programs[key]

    def __len__(self) -> int:
        return len(self._programs)

    def linked(self) -> list[Program]:
        """Every program linked so far."""
        return list(self._programs.values())

    def release(self) -> None:
        for prog in self._programs.values():
            prog.release()
        self._programs.clear()
