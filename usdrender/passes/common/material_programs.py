"""The programs of a pass that draws the scene's materials (G-buffer, forward, transparent):
one per material variant (usdrender/gpu/material_variants.py) that its frames draw, each with
only its variant's texture code and MaterialX graph case compiled in. A variant is compiled when
a frame first draws a material of it, so the first frame compiles what it draws and nothing
else; the session's program cache shares the programs between passes and graphs."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pass modules load without GL or USD (a pipeline is validated without them)
    import moderngl

    from usdrender.gpu.binder import Program
    from usdrender.gpu.material_variants import MaterialVariant

DYNAMIC = "dynamic"


class MaterialPrograms:
    """Holds no context (a pass instance outlives its graph): each call is handed the pass's."""

    def __init__(self, fragment: str, defines: dict[str, object] | None = None):
        self.fragment, self.defines = fragment, dict(defines or {})
        self._built: dict[object, tuple[Program, moderngl.VertexArray]] = {}
        # for benchmarks: draw every material with this variant, or with DYNAMIC (one program
        # choosing each input's texture branch per draw from uniforms: the code before variants)
        self.override: MaterialVariant | str | None = None

    def get(self, context, variant: MaterialVariant) -> tuple[Program, moderngl.VertexArray]:
        """The variant's program and vertex array (owned by ``context``), compiled at its
        first use."""
        variant = self.override or variant
        if variant not in self._built:
            if variant == DYNAMIC:
                defines, includes = self.defines, context.scene.graphs.includes()
            else:
                defines = {**self.defines, **variant.defines()}
                includes = context.scene.graphs.includes(variant.graph)
            program = context.program("geometry.vert", self.fragment, defines, includes=includes)
            self._built[variant] = (program, context.scene_vao(program))
        return self._built[variant]

    @property
    def variants(self) -> list[MaterialVariant]:
        """The variants compiled so far."""
        return sorted(v for v in self._built if v != DYNAMIC)

    def draw(self, context, prepare: Callable[[Program], None], commands: list[int] | None = None,
             opaque_only: bool = False) -> None:
        """Draw the scene's materials (or ``commands``, in order) with their variants'
        programs; ``prepare(program)`` sets the pass's uniforms and textures each time a
        program is about to draw (texture units differ from one program to another)."""
        def select(variant: MaterialVariant):
            program, vao = self.get(context, variant)
            prepare(program)
            return program, vao

        context.draw_materials(select, commands, opaque_only)
