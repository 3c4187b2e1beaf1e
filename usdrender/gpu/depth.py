"""Reversed-Z with a float depth buffer, for position reconstruction from depth.

A 24-bit depth buffer in GL's default [-1, 1] clip convention keeps about 6e-5 units of
precision at 10 units from a 0.1 near plane, which visibly moves sharp highlights when the
lighting pass rebuilds positions from depth. Reversed Z (near = 1, far = 0) in a 32-bit float
buffer with glClipControl(ZERO_TO_ONE) keeps the relative error near 2^-24 at every distance.
moderngl exposes neither, so the two GL 4.5 calls are made through EGL's proc-address lookup.
"""

from __future__ import annotations

import ctypes
from functools import cache

import moderngl
import numpy as np

from usdrender.gpu.conventions import CLEAR_DEPTH, DEPTH_FUNC  # noqa: F401  (re-exported)

GL_TEXTURE_2D = 0x0DE1
GL_TEXTURE_2D_ARRAY = 0x8C1A
GL_DEPTH_COMPONENT = 0x1902
GL_DEPTH_COMPONENT32F = 0x8CAC
GL_FLOAT = 0x1406
GL_LOWER_LEFT = 0x8CA1
GL_ZERO_TO_ONE = 0x935F


@cache
def _gl():
    egl = ctypes.CDLL("libEGL.so.1")
    egl.eglGetProcAddress.restype = ctypes.c_void_p
    egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]

    def fn(name: bytes, *argtypes):
        address = egl.eglGetProcAddress(name)
        if not address:
            raise RuntimeError(f"OpenGL function {name.decode()} is not available")
        return ctypes.CFUNCTYPE(None, *argtypes)(address)

    u, i, p = ctypes.c_uint, ctypes.c_int, ctypes.c_void_p
    return {
        "Enable": fn(b"glEnable", u),
        "Disable": fn(b"glDisable", u),
        "ClipControl": fn(b"glClipControl", u, u),
        "BindTexture": fn(b"glBindTexture", u, u),
        "TexImage2D": fn(b"glTexImage2D", u, i, i, i, i, i, u, u, p),
        "TexImage3D": fn(b"glTexImage3D", u, i, i, i, i, i, i, u, u, p),
        "GetTexImage": fn(b"glGetTexImage", u, i, u, u, p),
    }


def enable_reversed_z(ctx: moderngl.Context) -> None:
    """Clip-space z in [0, 1] (the projection matrices in scene/camera.py map near to 1)."""
    _gl()["ClipControl"](GL_LOWER_LEFT, GL_ZERO_TO_ONE)


def float_depth_texture(ctx: moderngl.Context, size: tuple[int, int]) -> moderngl.Texture:
    """A moderngl depth texture whose storage is re-specified as DEPTH_COMPONENT32F."""
    tex = ctx.depth_texture(size)
    gl = _gl()
    gl["BindTexture"](GL_TEXTURE_2D, tex.glo)
    gl["TexImage2D"](GL_TEXTURE_2D, 0, GL_DEPTH_COMPONENT32F, size[0], size[1], 0,
                     GL_DEPTH_COMPONENT, GL_FLOAT, None)
    gl["BindTexture"](GL_TEXTURE_2D, 0)
    return tex


def read_depth_array(tex: moderngl.TextureArray) -> np.ndarray:
    """(layers, height, width) window depths of a float_depth_texture_array (moderngl's own
    read asks for a colour format, which GL refuses for a depth texture)."""
    out = np.empty((tex.layers, tex.height, tex.width), np.float32)
    gl = _gl()
    gl["BindTexture"](GL_TEXTURE_2D_ARRAY, tex.glo)
    gl["GetTexImage"](GL_TEXTURE_2D_ARRAY, 0, GL_DEPTH_COMPONENT, GL_FLOAT, out.ctypes.data)
    gl["BindTexture"](GL_TEXTURE_2D_ARRAY, 0)
    return out


GL_CLIP_DISTANCE0 = 0x3000


def enable_clip_planes(count: int, slots: int = 8) -> None:
    """Turn on gl_ClipDistance[0 .. count) for the geometry passes (moderngl has no flag)."""
    gl = _gl()
    for i in range(slots):
        (gl["Enable"] if i < count else gl["Disable"])(GL_CLIP_DISTANCE0 + i)


def float_depth_texture_array(ctx: moderngl.Context, size: tuple[int, int],
                              layers: int) -> moderngl.TextureArray:
    """A moderngl texture array whose storage is re-specified as DEPTH_COMPONENT32F: a layer
    attached as a framebuffer's depth attachment, sampled as a sampler2DArray (compare mode
    off, so texture() and textureGather() return the window depths)."""
    tex = ctx.texture_array((size[0], size[1], layers), 1, dtype="f4")
    gl = _gl()
    gl["BindTexture"](GL_TEXTURE_2D_ARRAY, tex.glo)
    gl["TexImage3D"](GL_TEXTURE_2D_ARRAY, 0, GL_DEPTH_COMPONENT32F, size[0], size[1], layers,
                     0, GL_DEPTH_COMPONENT, GL_FLOAT, None)
    gl["BindTexture"](GL_TEXTURE_2D_ARRAY, 0)
    return tex
