"""The stage's DomeLights as a forward pass's background: one full-screen draw before the
geometry, which then covers it (the deferred lighting draws it where the G-buffer is empty)."""

from __future__ import annotations

import moderngl
import numpy as np
from pydantic import Field

from usdrender.gpu.scene_buffers import gl_matrix
from usdrender.gpu.shaders import program
from usdrender.passes.base import Frame, fullscreen_vao, set_uniform

BACKGROUND_FIELD = Field(True, description=(
    "show the stage's DomeLights where no geometry covers a pixel (alpha stays 0)"))


class DomeBackground:
    def __init__(self, ctx: moderngl.Context):
        self.program = program(ctx, "fullscreen.vert", "dome_background.frag")
        self.vao = fullscreen_vao(ctx, self.program)

    def draw(self, frame: Frame) -> None:
        """Into the bound framebuffer, every pixel, alpha 0; depth neither tested nor written."""
        prog = self.program
        frame.scene.dome.bind(prog)
        set_uniform(prog, "u_dome_background", True)
        set_uniform(prog, "u_inverse_view_projection",
                    gl_matrix(np.linalg.inv(frame.camera.view_projection)))
        set_uniform(prog, "u_size", (float(frame.width), float(frame.height)))
        frame.ctx.enable_only(moderngl.NOTHING)
        self.vao.render(vertices=3)

    def release(self) -> None:
        self.vao.release()
        self.program.release()
