"""Helpers shared by the screen-space passes (ssao, ssr): G-buffer and camera uniforms for
shaders/common/view_space.glsl, and depth-aware upsampling of reduced-resolution effects."""

from __future__ import annotations

import numpy as np

from usdrender.gpu.binder import Program
from usdrender.gpu.draw import FullScreen, gl_matrix, read_texture


def bind_view_space(prog: Program, io) -> None:
    """The wired depth and normal_material inputs and the camera uniforms."""
    prog.textures(u_depth=io.input("depth"), u_normal_material=io.input("normal_material"))
    cam = io.camera
    prog.uniforms(u_projection=gl_matrix(cam.projection), u_view=gl_matrix(cam.view),
                  u_size=(float(io.width), float(io.height)))


def upsample_by_depth(io, prog: Program, low, scale: int,
                      empty: tuple[float, float, float, float]) -> np.ndarray:
    """A reduced-resolution effect at the frame's resolution, upsampled by depth with
    shaders/depth_upsample.frag (for AOVs; the consuming passes upsample as they read)."""
    full = io.ctx.texture(io.size, 4, dtype="f4")
    draw = FullScreen(io.ctx, prog, full)
    prog.texture("u_low", low)
    prog.uniforms(u_scale=scale, u_empty=empty)
    bind_view_space(prog, io)
    draw.draw()
    pixels = read_texture(full, components=low.components)
    draw.release()
    full.release()
    return pixels
