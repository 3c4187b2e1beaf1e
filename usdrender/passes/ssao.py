"""Screen-space ambient occlusion from the G-buffer: the seed's hemisphere-kernel SSAO or
horizon-based GTAO (Jimenez et al. 2016), then a depth-aware blur. The lighting pass
multiplies only its ambient term by the result (see README)."""

from __future__ import annotations

from typing import Literal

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
from usdrender.passes.screen import FullScreen, bind_view_space

MAX_SAMPLES = 256
NOISE_SIZE = 4
SEED = 20140804  # fixed: the same frame renders the same AO
FALLOFF = 0.615  # XeGTAO's falloff range, as a fraction of the radius (also in gtao.frag)


def hemisphere_kernel(samples: int, rng: np.random.Generator) -> np.ndarray:
    """Points in the unit +z hemisphere: cosine-distributed directions, lengths uniform over
    [1 - FALLOFF, 1]. A sample at length l along w is occluded by a thick surface at distance
    t < l, so the expected occluded fraction is the cosine-weighted obscurance with XeGTAO's
    linear falloff (full up to 38.5 % of the radius, none at the radius): the same quantity
    GTAO estimates, so the two methods agree on what they measure."""
    u1, u2 = rng.uniform(0.0, 1.0, (2, samples))
    r, phi = np.sqrt(u1), 2.0 * np.pi * u2
    v = np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(1.0 - u1)], -1)
    v *= (1.0 - FALLOFF + FALLOFF * rng.uniform(0.0, 1.0, samples))[:, None]
    return np.concatenate([v, np.zeros((samples, 1))], axis=1).astype(np.float32)


class SsaoPass(RenderPass):
    type_name = "ssao"

    class Params(PassParams):
        method: Literal["ssao", "gtao"] = "ssao"
        radius: float = Field(0.5, gt=0.0, le=1000.0, description="world units")
        bias: float = Field(0.025, ge=0.0, le=10.0, description="ssao: depth bias, world units")
        samples: int = Field(16, ge=1, le=MAX_SAMPLES, description="ssao: kernel size")
        slices: int = Field(3, ge=1, le=16, description="gtao: directions per pixel")
        steps: int = Field(4, ge=1, le=32, description="gtao: taps per horizon")
        power: float = Field(1.0, gt=0.0, le=16.0, description="visibility ** power")
        blur_radius: int = Field(2, ge=0, le=16, description="AO texels; 0: no blur")
        half_resolution: bool = Field(True, description="AO at half resolution, upsampled by depth")

    def inputs(self) -> list[str]:
        return ["gbuffer.depth", "gbuffer.normal_material"]

    @property
    def scale(self) -> int:
        return 2 if self.params.half_resolution else 1

    def outputs(self) -> list[ResourceDesc]:
        return [ResourceDesc("ssao.low", 1, "f2", scale=self.scale), ResourceDesc("ssao", 1, "f2")]

    def aovs(self) -> dict[str, str]:
        return {"ssao": "ao: ambient visibility after the blur, 1 = unoccluded"}

    def setup(self, frame: Frame) -> None:
        ctx = frame.ctx
        self.blurred = frame.textures["ssao.low"]
        self.raw, self.blurred_x = (ctx.texture(self.blurred.size, 1, dtype="f2") for _ in range(2))
        # view-space normal and z per AO texel, written by the AO pass for the blur's taps
        self.surface = ctx.texture(self.blurred.size, 4, dtype="f4")
        defines = {"MAX_SAMPLES": MAX_SAMPLES, "NOISE_SIZE": NOISE_SIZE}
        shader = "ssao.frag" if self.params.method == "ssao" else "gtao.frag"
        self.main = FullScreen(ctx, program(ctx, "fullscreen.vert", shader, defines), self.raw,
                               self.surface)
        blur = program(ctx, "fullscreen.vert", "ssao_blur.frag")
        self.blur_x = FullScreen(ctx, blur, self.blurred_x)
        self.blur_y = FullScreen(ctx, blur, self.blurred)
        self.upsample = FullScreen(ctx, program(ctx, "fullscreen.vert", "depth_upsample.frag"),
                                   frame.textures["ssao"])
        rng = np.random.default_rng(SEED)
        if self.params.method == "ssao":
            noise = rng.uniform(-1.0, 1.0, (NOISE_SIZE, NOISE_SIZE, 3))
            noise[..., 2] = 0.0
            kernel = np.zeros((MAX_SAMPLES, 4), np.float32)
            kernel[: self.params.samples] = hemisphere_kernel(self.params.samples, rng)
            set_uniform(self.main.program, "u_kernel", kernel.tobytes())
        else:
            # slice rotation and step jitter, stratified over the tile so the blur averages
            # a full set of directions
            order = rng.permutation(NOISE_SIZE * NOISE_SIZE)
            noise = np.stack([(order + 0.5) / order.size,
                              rng.permutation(order.size) / order.size + 0.5 / order.size,
                              np.zeros(order.size)], -1).reshape(NOISE_SIZE, NOISE_SIZE, 3)
        self.noise = ctx.texture((NOISE_SIZE, NOISE_SIZE), 3, noise.astype(np.float32).tobytes(),
                                 dtype="f4")

    def execute(self, frame: Frame) -> None:
        p, prog = self.params, self.main.program
        unit = bind_view_space(prog, frame)
        self.noise.use(unit)
        set_uniform(prog, "u_noise", unit)
        for name, value in (("u_samples", p.samples), ("u_radius", p.radius), ("u_bias", p.bias),
                            ("u_power", p.power), ("u_slices", p.slices), ("u_steps", p.steps),
                            ("u_scale", self.scale)):
            set_uniform(prog, name, value)
        self.main.draw()
        blur = self.blur_x.program
        set_uniform(blur, "u_ao", 0)
        set_uniform(blur, "u_blur_radius", p.blur_radius)
        self.surface.use(1)
        set_uniform(blur, "u_surface", 1)
        for source, target, direction in ((self.raw, self.blur_x, (1, 0)),
                                          (self.blurred_x, self.blur_y, (0, 1))):
            source.use(0)
            set_uniform(blur, "u_direction", direction)
            target.draw()
        up = self.upsample.program
        self.blurred.use(0)
        set_uniform(up, "u_low", 0)
        set_uniform(up, "u_scale", self.scale)
        set_uniform(up, "u_empty", (1.0, 1.0, 1.0, 1.0))
        bind_view_space(up, frame, first_unit=1)
        self.upsample.draw()

    def read_aov(self, name: str, frame: Frame) -> Aov:
        return Aov(name, read_texture(frame.textures["ssao"]), ("ao",))
