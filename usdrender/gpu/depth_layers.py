"""Views of the scene's opaque casters rendered into layers of texture arrays: depth only for
the shadow maps' cascades, perspective maps and cube faces (gpu/shadow_maps.py) and the dome's
visibility directions (gpu/dome_visibility.py), and with colour targets for the surfaces the
dome's bounce lights (the same views, gpu/dome_visibility.py).

Each view is one indirect multi-draw of the casters it sees (gpu/shadow_culling.py) into one
layer: as the framebuffer's only attachment (no colour target), where a smaller view uses the
corner of a larger array's layer, or as its colour attachments over a depth buffer of its own."""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import moderngl
import numpy as np

from usdrender.gpu.conventions import CLEAR_DEPTH, DEPTH_FUNC
from usdrender.gpu.depth import float_depth_texture_array
from usdrender.gpu.shadow_culling import caster_bounds, in_frustum, instance_runs
from usdrender.scene.transparency import transparent_commands

GL_FRAMEBUFFER = 0x8D40
GL_DEPTH_ATTACHMENT = 0x8D00
GL_COLOR_ATTACHMENT0 = 0x8CE0


@cache
def _gl_function(name: bytes, *argtypes):
    """A GL entry point moderngl does not expose, through EGL's proc-address lookup."""
    egl = ctypes.CDLL("libEGL.so.1")
    egl.eglGetProcAddress.restype = ctypes.c_void_p
    egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
    address = egl.eglGetProcAddress(name)
    if not address:
        raise RuntimeError(f"OpenGL function {name.decode()} is not available")
    return ctypes.CFUNCTYPE(None, *argtypes)(address)


def framebuffer_texture_layer():
    """glFramebufferTextureLayer: one layer of an array as a framebuffer's attachment."""
    u, i = ctypes.c_uint, ctypes.c_int
    return _gl_function(b"glFramebufferTextureLayer", u, u, u, i, i)


@dataclass(frozen=True)
class ColourTargets:
    """What DepthLayers.render draws besides depth: ``program`` (``u_view_projection``, one
    output per array) into ``arrays``; ``each(k)`` sets the program's uniforms of view k."""

    program: object
    arrays: list[moderngl.TextureArray]
    each: Callable[[int], None] | None = None


class DepthLayers:
    """The GL objects depth views share across frames: arrays by name, a depth-only
    framebuffer per size, vertex arrays, and the casters' command rows and bounds."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self._arrays: dict[str, tuple[tuple[int, int], moderngl.TextureArray]] = {}
        # per map size: a depth-only framebuffer and the stand-in depth buffer it was made with
        self._targets: dict[int, tuple] = {}
        self._vaos: dict[tuple[int, int], moderngl.VertexArray] = {}
        self._casters: tuple = (None, None, None)  # key, caster command rows, their bounds
        self._commands: moderngl.Buffer | None = None  # every view's visible casters in turn
        self.draws = (0, 0)  # caster instances the last views drew, and every caster in every view

    def array(self, name: str, size: int, layers: int) -> moderngl.TextureArray:
        """The depth array ``name`` with ``layers`` layers of size x size (kept while the same)."""
        held = self._arrays.get(name)
        if held and held[0] == (size, layers):
            return held[1]
        if held:
            held[1].release()
        tex = float_depth_texture_array(self.ctx, (size, size), layers)
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        tex.repeat_x = tex.repeat_y = False
        self._arrays[name] = ((size, layers), tex)
        return tex

    def _target(self, size: int) -> moderngl.Framebuffer:
        """A depth-only framebuffer of ``size``; its depth attachment is replaced by the layer
        being drawn (moderngl cannot attach one layer of an array)."""
        if size not in self._targets:
            stand_in = self.ctx.depth_renderbuffer((size, size))
            fbo = self.ctx.framebuffer([], depth_attachment=stand_in)
            self._targets[size] = (fbo, stand_in)
        return self._targets[size][0]

    def _casters_of(self, gpu, transparent_opaque: bool) -> tuple:
        """The indirect command rows of the opaque surfaces (transparent ones cast no shadow,
        unless the pipeline draws them opaque: it has no transparent pass) and their world
        bounds, kept while the scene's buffers stay the same."""
        key = (id(gpu), gpu.generation, transparent_opaque)
        if self._casters[0] != key:
            see_through = set() if transparent_opaque else set(
                transparent_commands(gpu.scene, gpu.command_owners))
            rows = gpu.command_rows()
            keep = np.array([c for c in range(len(rows)) if c not in see_through], np.int64)
            bounds = caster_bounds(gpu.scene.meshes, [gpu.command_owners[c] for c in keep])
            self._casters = (key, rows[keep] if keep.size else rows[:0], bounds)
        return self._casters[1], self._casters[2]

    def caster_boxes(self, gpu, transparent_opaque: bool) -> np.ndarray:
        """(K, 2, 3) world boxes of the casters (per instance, or per mesh for many)."""
        return self._casters_of(gpu, transparent_opaque)[1].boxes

    def _view_commands(self, gpu, views: list, transparent_opaque: bool, keep: list | None = None
                       ) -> tuple[moderngl.Buffer | None, list[tuple[int, int]]]:
        """One buffer with each view's visible casters in turn, and (first, count) per view;
        ``keep``: per view, None or a (K,) mask of the caster_boxes it may draw."""
        rows, bounds = self._casters_of(gpu, transparent_opaque)
        parts, spans, first = [], [], 0
        for k, m in enumerate(views):
            seen = in_frustum(bounds.boxes, m.view_projection)
            if keep is not None and keep[k] is not None:
                seen &= keep[k]
            visible = instance_runs(rows, bounds, seen)
            parts.append(visible)
            spans.append((first, len(visible)))
            first += len(visible)
        instances = int(rows[:, 1].sum()) if len(rows) else 0
        drawn = sum(int(p[:, 1].sum()) for p in parts)
        self.draws = (drawn, instances * len(views))
        if first == 0:
            return None, spans
        data = np.ascontiguousarray(np.concatenate(parts), dtype=np.uint32).tobytes()
        if self._commands is None or self._commands.size < len(data):
            if self._commands is not None:
                self._commands.release()
            self._commands = self.ctx.buffer(reserve=len(data))
        self._commands.write(data)
        return self._commands, spans

    def render(self, context, views: list[tuple], transparent_opaque: bool, keep: list | None = None,
               colour: ColourTargets | None = None) -> None:
        """Draw each view's casters. A view has ``view_projection`` (world to clip, reversed Z)
        and ``size`` (texels per side). Depth only (no ``colour``): each (view, array, layer)
        into that layer of a depth array, in its corner of ``size`` (at most the array's).
        With ``colour``: each (view, layer) with its program into that layer of every one of
        its arrays (of one size, at most the views'), cleared to 0, the view's square scaled to
        them, over a depth buffer of their own. ``keep``: per view, None (every caster) or a
        mask of the caster_boxes it draws."""
        if not views:
            return
        gpu = context.scene
        commands, spans = self._view_commands(gpu, [v[0] for v in views], transparent_opaque, keep)
        program = colour.program if colour is not None else context.program("shadow_depth.vert",
                                                                             "shadow_depth.frag")
        key = (id(program), gpu.vbo.glo)
        if key not in self._vaos:
            self._vaos[key] = gpu.vertex_array(program)
        vao = self._vaos[key]
        ctx = self.ctx
        attach = framebuffer_texture_layer()
        gpu.bind_storage()
        ctx.enable_only(ctx.DEPTH_TEST)
        ctx.depth_func = DEPTH_FUNC  # reversed Z, as the camera's
        for k, (entry, (first, count)) in enumerate(zip(views, spans, strict=True)):
            side = self._use_layer(attach, entry, colour)
            ctx.viewport = (0, 0, side, side)
            program.set("u_view_projection",
                        np.ascontiguousarray(entry[0].view_projection.T, dtype=np.float32).tobytes())
            if colour is not None and colour.each is not None:
                colour.each(k)
            if count:
                vao.render_indirect(commands, mode=moderngl.TRIANGLES, count=count, first=first)
        ctx.disable(ctx.DEPTH_TEST)
        ctx.viewport = (0, 0, *context.size)

    def _use_layer(self, attach, entry: tuple, colour: ColourTargets | None) -> int:
        """The framebuffer of one view of ``render`` in use, its layers attached and cleared:
        the side of the square it draws."""
        if colour is None:
            view, array, layer = entry
            fbo = self._target(array.width)
            fbo.use()
            attach(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, array.glo, 0, layer)
            # the far plane: nothing casts there (only the view's corner of the layer)
            fbo.clear(depth=CLEAR_DEPTH, viewport=(0, 0, view.size, view.size))
            return view.size
        _, layer = entry
        side = colour.arrays[0].width
        fbo = self._colour_target(side, tuple(a.dtype for a in colour.arrays))
        fbo.use()
        for i, array in enumerate(colour.arrays):
            attach(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0 + i, array.glo, 0, layer)
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=CLEAR_DEPTH, viewport=(0, 0, side, side))
        return side

    def colour_array(self, name: str, size: int, layers: int, dtype: str = "f2") -> moderngl.TextureArray:
        """The RGBA array ``name`` (``dtype`` "f2" or "f4") with ``layers`` layers of size x
        size (kept while the same), for what a view's surfaces carry besides their depth."""
        held = self._arrays.get(name)
        if held and held[0] == (size, layers, dtype):
            return held[1]
        if held:
            held[1].release()
        tex = self.ctx.texture_array((size, size, layers), 4, dtype=dtype)
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        tex.repeat_x = tex.repeat_y = False
        self._arrays[name] = ((size, layers, dtype), tex)
        return tex

    def _colour_target(self, size: int, dtypes: tuple[str, ...]) -> moderngl.Framebuffer:
        """A framebuffer of ``size`` with colour stand-ins of ``dtypes`` and a depth stand-in;
        its colour attachments are replaced by the layers being drawn, its depth is its own."""
        key = (size, dtypes)  # beside the depth-only targets, keyed by size alone
        if key not in self._targets:
            colours = [self.ctx.renderbuffer((size, size), 4, dtype=d) for d in dtypes]
            depth = self.ctx.depth_renderbuffer((size, size))
            self._targets[key] = (self.ctx.framebuffer(colours, depth_attachment=depth), *colours, depth)
        return self._targets[key][0]

    def gl_objects(self) -> list:
        objects = [tex for _, tex in self._arrays.values()]
        objects += [obj for target in self._targets.values() for obj in target]
        objects += list(self._vaos.values())
        return objects + ([self._commands] if self._commands is not None else [])

    def release(self) -> None:
        for _, tex in self._arrays.values():
            tex.release()
        for target in self._targets.values():
            for obj in target:
                obj.release()
        for vao in self._vaos.values():
            vao.release()
        if self._commands is not None:
            self._commands.release()
            self._commands = None
