"""Texture formats the passes declare, as plain data: importable without GL, so pipelines are
validated and passes listed without a context."""

from __future__ import annotations

from dataclasses import dataclass

_BYTES = {"f1": 1, "nu1": 1, "u1": 1, "f2": 2, "nu2": 2, "u2": 2, "f4": 4, "u4": 4, "i4": 4}


@dataclass(frozen=True)
class TextureFormat:
    """A texture the graph allocates: components and moderngl dtype, a size of 1/scale of the
    frame's (rounded up, or down for mip-like chains), and its sampling filter."""

    components: int
    dtype: str  # moderngl dtype: f1, f2, f4, nu2, u2, ...
    depth: bool = False
    scale: int = 1
    round_down: bool = False
    linear: bool = False  # LINEAR filtering (else NEAREST)

    def size(self, width: int, height: int) -> tuple[int, int]:
        if self.round_down:
            return width // self.scale, height // self.scale
        return -(-width // self.scale), -(-height // self.scale)

    @property
    def bytes_per_texel(self) -> int:
        return 4 if self.depth else _BYTES[self.dtype] * self.components

    def bytes(self, width: int, height: int) -> int:
        w, h = self.size(width, height)
        return self.bytes_per_texel * w * h

    def describe(self) -> str:
        kind = "depth32f" if self.depth else f"{self.components}x{self.dtype}"
        return kind + (f" at 1/{self.scale}" if self.scale != 1 else "")
