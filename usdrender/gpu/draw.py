"""GL helpers the passes share: texture allocation and readback, full-screen draws into
targets, and drawing the scene with the camera's clipping planes."""

from __future__ import annotations

import moderngl
import numpy as np

from usdrender.gpu.binder import Program
from usdrender.gpu.depth import enable_clip_planes, float_depth_texture
from usdrender.passes.base import TextureFormat

_READ_TYPES = {"f1": np.uint8, "nu1": np.uint8, "f2": np.float16, "nu2": np.uint16,
               "u2": np.uint16, "f4": np.float32}


def allocate(ctx: moderngl.Context, fmt: TextureFormat, frame_size: tuple[int, int]) -> moderngl.Texture:
    size = fmt.size(*frame_size)
    size = (max(size[0], 1), max(size[1], 1))
    tex = float_depth_texture(ctx, size) if fmt.depth else ctx.texture(size, fmt.components,
                                                                       dtype=fmt.dtype)
    flt = moderngl.LINEAR if fmt.linear else moderngl.NEAREST
    tex.filter = (flt, flt)
    tex.repeat_x = tex.repeat_y = False
    return tex


def read_texture(tex: moderngl.Texture, components: int | None = None) -> np.ndarray:
    """Texture contents, top row first (GL's origin is bottom-left): float32 H x W x C for
    float and normalized formats, the raw integers for integer formats."""
    if tex.depth:
        data = np.frombuffer(tex.read(), dtype=np.float32).reshape(tex.height, tex.width, 1)
    else:
        arr = np.frombuffer(tex.read(), dtype=_READ_TYPES[tex.dtype])
        data = arr.reshape(tex.height, tex.width, tex.components)
        if tex.dtype in ("f1", "nu1"):
            data = data.astype(np.float32) / 255.0
        elif tex.dtype == "nu2":
            data = data.astype(np.float32) / 65535.0
        elif tex.dtype != "u2":
            data = data.astype(np.float32)
    data = data[::-1]
    if components is not None:
        data = data[:, :, :components]
    return np.ascontiguousarray(data)


class FullScreen:
    """One program drawing a full-screen triangle into one texture (and ``more`` of the same
    size, for shaders with further outputs)."""

    def __init__(self, ctx: moderngl.Context, program: Program, target: moderngl.Texture,
                 *more: moderngl.Texture):
        self.ctx, self.program, self.target = ctx, program, target
        self.vao = ctx.vertex_array(program.mgl, [])
        self.fbo = ctx.framebuffer(color_attachments=[target, *more])

    def draw(self, blend: bool = False) -> None:
        self.fbo.use()
        self.ctx.viewport = (0, 0, self.target.width, self.target.height)
        self.ctx.enable_only(moderngl.BLEND if blend else moderngl.NOTHING)
        self.vao.render(vertices=3)

    def release(self) -> None:
        self.vao.release()
        self.fbo.release()


def gl_matrix(m: np.ndarray) -> bytes:
    """Bytes of a column-vector-convention matrix as GLSL's column-major mat4 expects."""
    return np.ascontiguousarray(m.T, dtype=np.float32).tobytes()


def draw_scene(scene, camera, program: Program, vao: moderngl.VertexArray,
               commands: list[int] | None = None) -> None:
    """Draw the scene (or only ``commands``, in that order) with a program built on
    geometry.vert: camera uniforms, the camera's clipping planes enabled only for these draws."""
    program.set("u_view_projection", gl_matrix(camera.view_projection))
    planes = np.zeros((8, 4), dtype=np.float32)
    planes[: len(camera.clip_planes)] = camera.clip_planes
    program.set("u_clip_planes", [tuple(p) for p in planes])
    enable_clip_planes(len(camera.clip_planes))
    try:
        if commands is None:
            scene.draw(program, vao)
        else:
            scene.draw_commands(program, vao, commands)
    finally:
        enable_clip_planes(0)
