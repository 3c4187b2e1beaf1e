"""GLSL loading from shaders/: `#include "file"` expansion and compile errors mapped to file:line."""

from __future__ import annotations

import re
from importlib import resources
from pathlib import Path

import moderngl

from usdrender.errors import UsdRenderError

_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$')
_ERROR_REF = re.compile(r"\b(\d+):(\d+)\((\d+)\)")


class ShaderError(UsdRenderError):
    """A shader failed to compile or link; the message names the GLSL file and line."""


def shader_dir() -> Path:
    """shaders/ inside an installed wheel, else the repository's top-level shaders/."""
    packaged = Path(str(resources.files("usdrender"))) / "shaders"
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parents[2] / "shaders"


class ShaderSource:
    """One expanded GLSL stage and the file table its #line directives refer to."""

    def __init__(self, name: str, defines: dict[str, object] | None = None,
                 includes: dict[str, str] | None = None):
        """``includes``: generated text replacing included files by name (the scene's MaterialX
        graphs in place of common/material_graphs.glsl)."""
        self.files: list[str] = []
        self._seen: set[str] = set()
        self._includes = includes or {}
        body = self._expand(name)
        version, _, rest = body.partition("\n")
        define_lines = "".join(f"#define {k} {v}\n" for k, v in (defines or {}).items())
        # #line 2 0: the line after #version is line 2 of file 0
        self.text = f"{version}\n{define_lines}#line 2 0\n{rest}"

    def _expand(self, name: str) -> str:
        path = shader_dir() / name
        try:
            text = self._includes[name] if name in self._includes else path.read_text()
        except OSError as exc:
            raise ShaderError(f"shader {name}: {exc.strerror}") from None
        lines = text.splitlines()
        index = len(self.files)
        self.files.append(name)
        out = []
        for number, line in enumerate(lines, start=1):
            m = _INCLUDE.match(line)
            if not m:
                out.append(line)
                continue
            include = m.group(1)
            if include not in self._seen:  # include once: shared files hold no guards
                self._seen.add(include)
                out.append(f"#line 1 {len(self.files)}")
                out.append(self._expand(include))
            out.append(f"#line {number + 1} {index}")
        return "\n".join(out)

    def map_errors(self, log: str) -> str:
        def repl(m: re.Match) -> str:
            file_index = int(m.group(1))
            name = self.files[file_index] if file_index < len(self.files) else f"<{file_index}>"
            return f"shaders/{name}:{m.group(2)}"

        return _ERROR_REF.sub(repl, log)


def program(ctx: moderngl.Context, vertex: str, fragment: str | None = None,
            defines: dict[str, object] | None = None,
            includes: dict[str, str] | None = None) -> moderngl.Program:
    vs = ShaderSource(vertex, defines, includes)
    fs = ShaderSource(fragment, defines, includes) if fragment else None
    try:
        return ctx.program(vertex_shader=vs.text, fragment_shader=fs.text if fs else None)
    except moderngl.Error as exc:
        text = str(exc)
        mapped = vs.map_errors(text) if "vertex" in text.lower().split("\n")[0] else (
            fs.map_errors(text) if fs else text)
        raise ShaderError(" ".join(mapped.split())) from None


def compute(ctx: moderngl.Context, name: str, defines: dict[str, object] | None = None):
    src = ShaderSource(name, defines)
    try:
        return ctx.compute_shader(src.text)
    except moderngl.Error as exc:
        raise ShaderError(" ".join(src.map_errors(str(exc)).split())) from None
