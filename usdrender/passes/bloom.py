"""HDR bloom (Jimenez 2014): bright pass with threshold and soft knee (off by default, as in
physically based set-ups), a chain of 13-tap downsamples to 1/2, 1/4, ... resolution, tent
upsamples accumulated back up, added to the HDR image before tone mapping."""

from __future__ import annotations

import moderngl
import numpy as np
from pydantic import Field

from usdrender.gpu.shaders import program
from usdrender.passes.base import (
    Aov,
    Frame,
    PassParams,
    RenderPass,
    ResourceDesc,
    read_texture,
    set_uniform,
)


def bilinear_upsample(low: np.ndarray, width: int, height: int) -> np.ndarray:
    """GL LINEAR sampling with clamp-to-edge at the pixel centres of a width x height image
    (rows top first, like read_texture; GL's bottom-up sampling is the same by symmetry)."""
    h, w = low.shape[:2]

    def axis(n_out: int, n_in: int):
        c = np.clip((np.arange(n_out) + 0.5) * n_in / n_out - 0.5, 0.0, n_in - 1)
        i0 = np.floor(c).astype(int)
        i1 = np.minimum(i0 + 1, n_in - 1)
        return i0, i1, (c - i0)[:, None]

    y0, y1, fy = axis(height, h)
    x0, x1, fx = axis(width, w)
    rows = low[y0] * (1 - fy[..., None]) + low[y1] * fy[..., None]
    return rows[:, x0] * (1 - fx) + rows[:, x1] * fx


def level_sizes(width: int, height: int, levels: int) -> list[tuple[int, int]]:
    sizes = []
    w, h = width, height
    for _ in range(levels):
        if w < 2 or h < 2:
            break
        w, h = w // 2, h // 2
        sizes.append((w, h))
    # an image one pixel wide or high still gets one level: the composite reads level 0
    return sizes or [(max(1, width // 2), max(1, height // 2))]


class BloomPass(RenderPass):
    type_name = "bloom"

    class Params(PassParams):
        intensity: float = Field(0.04, ge=0.0, le=100.0, description="bloom added = intensity x blur")
        threshold: float = Field(0.0, ge=0.0, le=1e6, description="bright pass; 0: off")
        knee: float = Field(0.5, ge=0.0, le=1.0, description="soft knee, fraction of threshold")
        levels: int = Field(6, ge=1, le=16, description="downsample levels (1/2, 1/4, ...)")
        radius: float = Field(1.0, gt=0.0, le=8.0, description="tent radius, texels of each level")
        source: str = Field("hdr.transparent", description="HDR image to bloom")

    def inputs(self) -> list[str]:
        return [self.params.source]

    def outputs(self) -> list[ResourceDesc]:
        return [ResourceDesc("hdr.bloom", 4, "f2")]

    def aovs(self) -> dict[str, str]:
        return {"bloom": "R G B: the bloom added to the HDR image (before intensity)"}

    def setup(self, frame: Frame) -> None:
        ctx = frame.ctx
        self.down = program(ctx, "fullscreen.vert", "bloom_down.frag")
        self.up = program(ctx, "fullscreen.vert", "bloom_up.frag")
        self.composite = program(ctx, "fullscreen.vert", "bloom_up.frag", {"COMPOSITE": 1})
        self.levels = []
        for size in level_sizes(frame.width, frame.height, self.params.levels):
            tex = ctx.texture(size, 4, dtype="f2")
            tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
            tex.repeat_x = tex.repeat_y = False
            self.levels.append((tex, ctx.framebuffer(color_attachments=[tex])))
        self.vao_down = ctx.vertex_array(self.down, [])
        self.vao_up = ctx.vertex_array(self.up, [])
        self.vao_composite = ctx.vertex_array(self.composite, [])
        self.fbo = ctx.framebuffer(color_attachments=[frame.textures["hdr.bloom"]])

    def execute(self, frame: Frame) -> None:
        ctx, p = frame.ctx, self.params
        source = frame.textures[p.source]
        source.filter = (moderngl.LINEAR, moderngl.LINEAR)
        ctx.enable_only(moderngl.NOTHING)
        set_uniform(self.down, "u_threshold", p.threshold)
        set_uniform(self.down, "u_knee", p.knee * p.threshold)
        previous = source
        for i, (tex, fbo) in enumerate(self.levels):
            previous.use(0)
            set_uniform(self.down, "u_source", 0)
            set_uniform(self.down, "u_texel", (1.0 / previous.width, 1.0 / previous.height))
            set_uniform(self.down, "u_prefilter", i == 0)
            fbo.use()
            ctx.viewport = (0, 0, *tex.size)
            self.vao_down.render(vertices=3)
            previous = tex
        source.filter = (moderngl.NEAREST, moderngl.NEAREST)
        # accumulate upwards: level i += tent(level i + 1)
        ctx.enable_only(moderngl.BLEND)
        ctx.blend_func = moderngl.ONE, moderngl.ONE
        set_uniform(self.up, "u_radius", p.radius)
        for (small, _), (tex, fbo) in zip(self.levels[:0:-1], self.levels[-2::-1], strict=True):
            small.use(0)
            set_uniform(self.up, "u_source", 0)
            set_uniform(self.up, "u_target_size", (float(tex.width), float(tex.height)))
            fbo.use()
            ctx.viewport = (0, 0, *tex.size)
            self.vao_up.render(vertices=3)
        ctx.enable_only(moderngl.NOTHING)
        prog = self.composite
        self.levels[0][0].use(0)
        source.use(1)
        for name, value in (("u_source", 0), ("u_hdr", 1), ("u_radius", p.radius),
                            ("u_intensity", p.intensity), ("u_normalize", 1.0 / len(self.levels)),
                            ("u_target_size", (float(frame.width), float(frame.height)))):
            set_uniform(prog, name, value)
        self.fbo.use()
        ctx.viewport = (0, 0, frame.width, frame.height)
        self.vao_composite.render(vertices=3)

    def read_aov(self, name: str, frame: Frame) -> Aov:
        """The bloom the composite added (before intensity): the half-resolution level
        bilinearly upsampled as GL's texture() does, over the level count."""
        low = read_texture(self.levels[0][0], components=3).astype(np.float64)
        pixels = bilinear_upsample(low, frame.width, frame.height) / len(self.levels)
        return Aov(name, pixels.astype(np.float32), ("R", "G", "B"))
