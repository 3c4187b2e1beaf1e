"""The screen-space shadow mask on the GPU (docs/lights.md, "Shadow mask"): one half-float
layer per shadowed light (ShadowLight record k in layer k), each texel the lit fraction of the
G-buffer's surface at that pixel, which the lighting pass reads in place of filtering the maps.
At half resolution a second array holds the lights' lit fractions at every other pixel, which
the full-resolution layers are upsampled from.

Up to ``LAYERS_PER_DRAW`` layers are written by one full-screen draw, each layer attached to
its own colour attachment (moderngl cannot attach one layer of an array: its framebuffer's
stand-in renderbuffers are replaced by the layers, as gpu/depth_layers.py does for depth)."""

from __future__ import annotations

import moderngl

from usdrender.gpu.depth_layers import framebuffer_texture_layer

GL_FRAMEBUFFER = 0x8D40
GL_COLOR_ATTACHMENT0 = 0x8CE0
LAYERS_PER_DRAW = 8  # GL's minimum of MAX_DRAW_BUFFERS (llvmpipe's too)


class MaskLayers:
    """A half-float texture array (kept while its size and layer count stay the same) and a
    framebuffer per count of layers a draw writes."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self.array: moderngl.TextureArray | None = None
        self._targets: dict[int, tuple[moderngl.Framebuffer, list]] = {}

    def allocate(self, size: tuple[int, int], layers: int) -> moderngl.TextureArray:
        shape = (size[0], size[1], max(layers, 1))  # a layer at least: always a valid texture
        if self.array is None or self.array.size != shape:
            self.release()
            self.array = self.ctx.texture_array(shape, 1, dtype="f2")
            self.array.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self.array.repeat_x = self.array.repeat_y = False
        return self.array

    def target(self, batch: range) -> moderngl.Framebuffer:
        """A framebuffer whose attachment i is layer ``batch[i]`` of the array, in use (its
        viewport the array's size)."""
        held = self._targets.get(len(batch))
        if held is None:
            stand_ins = [self.ctx.renderbuffer(self.array.size[:2], 1, dtype="f2") for _ in batch]
            held = (self.ctx.framebuffer(stand_ins), stand_ins)
            self._targets[len(batch)] = held
        fbo = held[0]
        fbo.use()
        attach = framebuffer_texture_layer()
        for i, layer in enumerate(batch):
            attach(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0 + i, self.array.glo, 0, layer)
        return fbo

    def gl_objects(self) -> list:
        objects = [self.array] if self.array is not None else []
        return objects + [obj for fbo, stand_ins in self._targets.values() for obj in (fbo, *stand_ins)]

    def release(self) -> None:
        for fbo, stand_ins in self._targets.values():
            fbo.release()
            for rb in stand_ins:
                rb.release()
        self._targets.clear()
        if self.array is not None:
            self.array.release()
            self.array = None


class ShadowMask:
    """The mask the lighting pass reads (``full``) and, at half resolution, the lit fractions
    it is upsampled from (``half``)."""

    def __init__(self, ctx: moderngl.Context, programs=None):
        """``programs``: unused (a Resource's maker receives the session's cache)."""
        self.full = MaskLayers(ctx)
        self.half = MaskLayers(ctx)
        self.layers = 0  # records resolved this frame

    def allocate(self, size: tuple[int, int], layers: int, half: bool) -> None:
        """The arrays for ``layers`` records at the frame's ``size``."""
        self.full.allocate(size, layers)
        if half:
            self.half.allocate(((size[0] + 1) // 2, (size[1] + 1) // 2), layers)
        else:
            self.half.release()
        self.layers = layers

    def batches(self) -> list[range]:
        """The records of each draw: LAYERS_PER_DRAW at most."""
        return [range(first, min(first + LAYERS_PER_DRAW, self.layers))
                for first in range(0, self.layers, LAYERS_PER_DRAW)]

    def bind(self, program) -> None:
        """The mask, for a program compiled with SHADOW_MASK (common/shadow_mask.glsl)."""
        program.texture("u_shadow_mask", self.full.array)

    def gl_objects(self) -> list:
        return [*self.full.gl_objects(), *self.half.gl_objects()]

    def release(self) -> None:
        self.full.release()
        self.half.release()
