"""Helpers shared by the screen-space passes (ssao, ssr): G-buffer and camera uniforms for
shaders/common/view_space.glsl, and depth-aware upsampling of reduced-resolution effects."""

from __future__ import annotations

import numpy as np

from usdrender.gpu.binder import Program
from usdrender.gpu.conventions import gl_matrix
from usdrender.gpu.draw import FullScreen
from usdrender.gpu.textures import read_texture


def bind_view_space(prog: Program, context) -> None:
    """The wired depth and normal_material inputs and the camera uniforms."""
    prog.textures(u_depth=context.input("depth"), u_normal_material=context.input("normal_material"))
    cam = context.camera
    prog.uniforms(u_projection=gl_matrix(cam.projection), u_view=gl_matrix(cam.view),
                  u_size=(float(context.width), float(context.height)))


def separable_blur(context, first, second, radius: int,
                   textures: tuple[str, str, str] = ("raw", "blurred_x", "surface")) -> None:
    """shaders/ssao_blur.frag along x into ``first``, then along y into ``second`` (FullScreen
    draws of the same program), from the pass's internal ``raw`` texture through
    ``blurred_x``, weighted by its ``surface`` texture (view normal and z per texel);
    ``textures``: those three internal textures' names."""
    raw, blurred_x, surface = textures
    blur = first.program
    blur.set("u_blur_radius", radius)
    blur.texture("u_surface", context.texture(surface))
    for source, target, direction in ((context.texture(raw), first, (1, 0)),
                                      (context.texture(blurred_x), second, (0, 1))):
        blur.texture("u_ao", source)
        blur.set("u_direction", direction)
        target.draw()


def upsample_by_depth(context, prog: Program, low, scale: int,
                      empty: tuple[float, float, float, float]) -> np.ndarray:
    """A reduced-resolution effect at the frame's resolution, upsampled by depth with
    shaders/depth_upsample.frag (for AOVs; the consuming passes upsample as they read)."""
    full = context.ctx.texture(context.size, 4, dtype="f4")
    draw = FullScreen(context.ctx, prog, full)
    prog.texture("u_low", low)
    prog.uniforms(u_scale=scale, u_empty=empty)
    bind_view_space(prog, context)
    draw.draw()
    pixels = read_texture(full, components=low.components)
    draw.release()
    full.release()
    return pixels
