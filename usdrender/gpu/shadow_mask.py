"""The screen-space shadow mask on the GPU (docs/lights.md, "Shadow mask"): one half-float
layer per shadowed light (ShadowLight record k in layer k), each texel the lit fraction of the
G-buffer's surface at that pixel, which the lighting pass reads in place of filtering the maps.
At half or quarter resolution coarser arrays hold the lights' lit fractions at every other (every
fourth) pixel, which the full-resolution layers are upsampled from, level by level.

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
    framebuffer per count of layers a draw writes, with a depth buffer where the level is
    upsampled from a coarser one: the upsample's estimate marks the texels it wrote in it, so
    that the exact draw after it shades only the others (llvmpipe tests depth before a shader
    that neither discards nor writes depth, and skips it for a block of pixels that all fail)."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self.array: moderngl.TextureArray | None = None
        self._targets: dict[int, tuple[moderngl.Framebuffer, list]] = {}
        self.depth = False  # whether its framebuffers have a depth buffer (upsampled levels)

    def allocate(self, size: tuple[int, int], layers: int, depth: bool = False) -> moderngl.TextureArray:
        shape = (size[0], size[1], max(layers, 1))  # a layer at least: always a valid texture
        if depth != self.depth:
            self._release_targets()
            self.depth = depth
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
            size = self.array.size[:2]
            stand_ins = [self.ctx.renderbuffer(size, 1, dtype="f2") for _ in batch]
            depth = [self.ctx.depth_renderbuffer(size)] if self.depth else []
            held = (self.ctx.framebuffer(stand_ins, *depth), [*stand_ins, *depth])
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

    def _release_targets(self) -> None:
        for fbo, stand_ins in self._targets.values():
            fbo.release()
            for rb in stand_ins:
                rb.release()
        self._targets.clear()

    def release(self) -> None:
        self._release_targets()
        if self.array is not None:
            self.array.release()
            self.array = None


class ShadowMask:
    """The mask the lighting pass reads (``full``) and, below full resolution, the coarser
    levels it is upsampled from: ``levels[i]`` holds every 2^i-th pixel in x and y
    (``levels[0]`` is ``full``); the coarsest is filtered, each finer one upsampled from the
    one below it."""

    def __init__(self, ctx: moderngl.Context, programs=None):
        """``programs``: unused (a Resource's maker receives the session's cache)."""
        self.ctx = ctx
        self.full = MaskLayers(ctx)
        self.levels: list[MaskLayers] = [self.full]
        self.layers = 0  # records resolved this frame

    def allocate(self, size: tuple[int, int], layers: int, steps: int) -> None:
        """The arrays for ``layers`` records at the frame's ``size``, with ``steps`` levels
        below full resolution (0: full, 1: half, 2: quarter)."""
        while len(self.levels) > steps + 1:
            self.levels.pop().release()
        while len(self.levels) < steps + 1:
            self.levels.append(MaskLayers(self.ctx))
        for level, layers_of in enumerate(self.levels):
            scale = 1 << level
            # a depth buffer where a level is upsampled (not the coarsest, filtered)
            layers_of.allocate(((size[0] + scale - 1) // scale, (size[1] + scale - 1) // scale), layers,
                               depth=level < steps)
        self.layers = layers

    def batches(self) -> list[range]:
        """The records of each draw: LAYERS_PER_DRAW at most."""
        return [range(first, min(first + LAYERS_PER_DRAW, self.layers))
                for first in range(0, self.layers, LAYERS_PER_DRAW)]

    def bind(self, program) -> None:
        """The mask, for a program compiled with SHADOW_MASK (common/shadow_mask.glsl)."""
        program.texture("u_shadow_mask", self.full.array)

    def gl_objects(self) -> list:
        return [obj for level in self.levels for obj in level.gl_objects()]

    def release(self) -> None:
        for level in self.levels:
            level.release()
        del self.levels[1:]
