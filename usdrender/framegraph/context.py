"""The frame graph's implementation of the PassContext protocol (usdrender/passes/base.py):
what one pass instance sees of the GL world: its wired inputs, its outputs, internal and
persistent textures (all allocated by the graph), programs from the session's cache, and GL
objects it makes through here, which are released with the graph."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

import moderngl
import numpy as np

from usdrender.gpu.binder import Program
from usdrender.gpu.draw import FullScreen, draw_scene
from usdrender.gpu.textures import read_texture

if TYPE_CHECKING:
    from usdrender.framegraph.wiring import Node
    from usdrender.gpu.scene_buffers import GpuScene
    from usdrender.gpu.shaders import ProgramCache
    from usdrender.scene.camera import CameraData
    from usdrender.scene.features import SceneFeatures


class GraphState(Protocol):
    """What a context reads of its graph (usdrender.framegraph.graph.RenderGraph)."""

    ctx: moderngl.Context
    host: Any  # the session's resources (graph.GraphHost)
    programs: ProgramCache
    gpu_scene: GpuScene
    camera: CameraData
    size: tuple[int, int]
    colour: Any
    stats: dict
    features: SceneFeatures
    textures: dict[str, Any]
    private: dict[tuple[str, str], moderngl.Texture]
    fresh: set[tuple[str, str]]


class GraphPassContext:
    def __init__(self, graph: GraphState, node: Node):
        self._graph, self._node = graph, node
        self.ctx: moderngl.Context = graph.ctx
        self.changed = True  # False after a run that left its persistent outputs unchanged
        self._owned: list = []

    # -- the frame ------------------------------------------------------------------------------
    @property
    def scene(self):
        """The GpuScene: buffers, material textures and the extracted Scene (``.scene``)."""
        return self._graph.gpu_scene

    @property
    def camera(self):
        return self._graph.camera

    @property
    def width(self) -> int:
        return self._graph.size[0]

    @property
    def height(self) -> int:
        return self._graph.size[1]

    @property
    def size(self) -> tuple[int, int]:
        return self._graph.size

    @property
    def colour(self):
        return self._graph.colour

    @property
    def stats(self) -> dict:
        """Pass figures for render.json."""
        return self._graph.stats

    @property
    def features(self):
        return self._graph.features

    @property
    def name(self) -> str:
        return self._node.name

    # -- resources ------------------------------------------------------------------------------
    def input(self, port: str):
        """The texture (or kept Resource object) wired to input ``port``; None for an unbound
        optional port."""
        key = self._node.inputs.get(port)
        return None if key is None else self._graph.textures[key]

    def output(self, port: str):
        """The texture (or kept Resource object) of output ``port``; None for an on-demand
        output that no live pass reads (not allocated)."""
        return self._graph.textures.get(f"{self.name}.{port}")

    def texture(self, name: str) -> moderngl.Texture:
        """An internal or persistent texture this pass declared."""
        return self._graph.private[(self.name, name)]

    def is_new(self, name: str) -> bool:
        """True until the pass has run once since this persistent texture was allocated."""
        return (self.name, name) in self._graph.fresh

    def program(self, vertex: str, fragment: str | None = None,
                defines: dict[str, object] | None = None, root=None,
                includes: dict[str, str] | None = None) -> Program:
        """``includes``: generated text for included files by name (``scene.shader_includes``:
        the scene's MaterialX graphs, for programs that draw materials)."""
        return self._graph.programs.program(vertex, fragment, defines, root, includes)

    def compute(self, name: str, defines: dict[str, object] | None = None, root=None) -> Program:
        return self._graph.programs.compute(name, defines, root)

    def ocio_program(self, processor):
        """The session's GPU program for an OCIO processor (kept for the session)."""
        return self._graph.host.ocio_program(processor)

    def own(self, obj):
        """Release ``obj`` with the graph; returns it."""
        self._owned.append(obj)
        return obj

    def framebuffer(self, color_attachments=(), depth_attachment=None) -> moderngl.Framebuffer:
        return self.own(self.ctx.framebuffer(color_attachments=list(color_attachments),
                                             depth_attachment=depth_attachment))

    def fullscreen(self, program: Program, target: moderngl.Texture,
                   *more: moderngl.Texture) -> FullScreen:
        return self.own(FullScreen(self.ctx, program, target, *more))

    def fullscreen_vao(self, program: Program) -> moderngl.VertexArray:
        return self.own(self.ctx.vertex_array(program.mgl, []))

    def scene_vao(self, program: Program) -> moderngl.VertexArray:
        """The scene's vertex array for a program built on geometry.vert."""
        return self.own(self.scene.vertex_array(program))

    def material_program(self, fragment: str, defines: dict[str, object] | None = None
                         ) -> tuple[Program, moderngl.VertexArray, int]:
        """A program that draws the scene's materials (geometry.vert, ``fragment``, the scene's
        MaterialX graphs compiled in), its vertex array, and how many graphs it holds (the pass
        checks that count before it draws: ``context.scene.graphs.check``)."""
        program = self.program("geometry.vert", fragment, defines, includes=self.scene.shader_includes)
        return program, self.scene_vao(program), self.scene.graphs.count

    def new_texture(self, size, components: int, data=None, dtype: str = "f1") -> moderngl.Texture:
        """A texture with contents the pass uploads itself (noise, lookup tables)."""
        return self.own(self.ctx.texture(size, components, data, dtype=dtype))

    def buffer(self, data=None, reserve: int = 0) -> moderngl.Buffer:
        return self.own(self.ctx.buffer(data, reserve=reserve))

    # -- drawing and reading ----------------------------------------------------------------------
    def draw_scene(self, program: Program, vao: moderngl.VertexArray,
                   commands: list[int] | None = None, textures: bool = True) -> None:
        draw_scene(self.scene, self.camera, lambda _variant: (program, vao), commands,
                   textures=textures)

    def draw_materials(self, select, commands: list[int] | None = None,
                       opaque_only: bool = False) -> None:
        draw_scene(self.scene, self.camera, select, commands, opaque_only)

    def read(self, texture: moderngl.Texture, components: int | None = None) -> np.ndarray:
        return read_texture(texture, components)

    def release(self) -> None:
        for obj in reversed(self._owned):
            obj.release()
        self._owned.clear()
