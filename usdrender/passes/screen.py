"""Helpers shared by the screen-space passes (ssao, ssr, bloom, fxaa): G-buffer and camera
uniforms for shaders/common/view_space.glsl, and full-screen draws into one target."""

from __future__ import annotations

import moderngl
import numpy as np

from usdrender.gpu.scene_buffers import gl_matrix
from usdrender.passes.base import Frame, read_texture, set_uniform


def bind_view_space(prog: moderngl.Program, frame: Frame, first_unit: int = 0) -> int:
    """Bind depth and normal_material and set the camera uniforms; returns the next free unit."""
    frame.textures["gbuffer.depth"].use(first_unit)
    frame.textures["gbuffer.normal_material"].use(first_unit + 1)
    set_uniform(prog, "u_depth", first_unit)
    set_uniform(prog, "u_normal_material", first_unit + 1)
    cam = frame.camera
    set_uniform(prog, "u_projection", gl_matrix(cam.projection))
    set_uniform(prog, "u_view", gl_matrix(cam.view))
    set_uniform(prog, "u_size", (float(frame.width), float(frame.height)))
    return first_unit + 2


class FullScreen:
    """One program drawing a full-screen triangle into one texture (and ``more`` of the same
    size, for shaders with further outputs)."""

    def __init__(self, ctx: moderngl.Context, prog: moderngl.Program, target: moderngl.Texture,
                 *more: moderngl.Texture):
        self.ctx, self.program, self.target = ctx, prog, target
        self.vao = ctx.vertex_array(prog, [])
        self.fbo = ctx.framebuffer(color_attachments=[target, *more])

    def draw(self, blend: bool = False) -> None:
        self.fbo.use()
        self.ctx.viewport = (0, 0, self.target.width, self.target.height)
        self.ctx.enable_only(moderngl.BLEND if blend else moderngl.NOTHING)
        self.vao.render(vertices=3)

    def release(self) -> None:
        """Its vertex array and framebuffer (not the program or the textures it was given)."""
        self.vao.release()
        self.fbo.release()


def upsample_by_depth(frame: Frame, prog: moderngl.Program, low: moderngl.Texture, scale: int,
                      empty: tuple[float, float, float, float]) -> np.ndarray:
    """A reduced-resolution effect at the frame's resolution, upsampled by depth with
    shaders/depth_upsample.frag (for AOVs; the consuming passes upsample as they read)."""
    full = frame.ctx.texture(frame.size, 4, dtype="f4")
    draw = FullScreen(frame.ctx, prog, full)
    low.use(0)
    set_uniform(prog, "u_low", 0)
    set_uniform(prog, "u_scale", scale)
    set_uniform(prog, "u_empty", empty)
    bind_view_space(prog, frame, first_unit=1)
    draw.draw()
    pixels = read_texture(full, components=low.components)
    draw.release()  # once per frame: a vertex array left behind grew the process every frame
    full.release()
    return pixels
