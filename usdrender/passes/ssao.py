"""Screen-space ambient occlusion from the G-buffer: hemisphere-kernel SSAO (Crytek's, normal-oriented) or
horizon-based GTAO (Jimenez et al. 2016), then a depth-aware blur. The lighting pass
multiplies only its ambient (dome) term by the result."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from usdrender.passes.base import AovSpec, Output, PassParams, Reflection, RenderPass, TextureFormat
from usdrender.passes.gbuffer import gbuffer_inputs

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
    """Ambient visibility from the G-buffer (1 = open): a hemisphere kernel or
    horizon-based GTAO, at half or full resolution, then a depth- and normal-aware blur and a
    depth-aware upsample."""

    type_name = "ssao"

    class Params(PassParams):
        method: Literal["ssao", "gtao"] = Field("ssao", description="hemisphere kernel or GTAO")
        radius: float = Field(0.5, gt=0.0, le=1000.0, description="world units")
        bias: float = Field(0.025, ge=0.0, le=10.0, description="ssao: depth bias, world units")
        samples: int = Field(16, ge=1, le=MAX_SAMPLES, description="ssao: kernel size")
        slices: int = Field(3, ge=1, le=16, description="gtao: directions per pixel")
        steps: int = Field(4, ge=1, le=32, description="gtao: taps per horizon")
        power: float = Field(1.0, gt=0.0, le=16.0, description="visibility ** power")
        blur_radius: int = Field(2, ge=0, le=16, description="AO texels; 0: no blur")
        half_resolution: bool = Field(True, description="AO at half resolution, upsampled by depth")

    @property
    def scale(self) -> int:
        return 2 if self.params.half_resolution else 1

    def reflect(self, features=None) -> Reflection:
        low = TextureFormat(1, "f2", scale=self.scale)
        return Reflection(
            inputs=gbuffer_inputs("depth", "normal_material"),
            outputs=[Output("out", TextureFormat(1, "f2"), alias="ssao",
                            description="ambient visibility at full resolution, 1 = open")],
            # the AO, its blur's two halves, and each AO texel's view-space normal and z (the
            # blur's taps read one texel each)
            internal={"raw": low, "blurred_x": low, "blurred": low,
                      "surface": TextureFormat(4, "f4", scale=self.scale)},
            aovs=[AovSpec("ssao", ("ao",), "data", sources=("ao", "ssao"), ssaa_filter="box",
                          description="ambient visibility after the blur, 1 = unoccluded")])

    def setup(self, context) -> None:
        defines = {"MAX_SAMPLES": MAX_SAMPLES, "NOISE_SIZE": NOISE_SIZE}
        shader = "ssao.frag" if self.params.method == "ssao" else "gtao.frag"
        self.main = context.fullscreen(context.program("fullscreen.vert", shader, defines),
                                  context.texture("raw"), context.texture("surface"))
        blur = context.program("fullscreen.vert", "ssao_blur.frag")
        self.blur_x = context.fullscreen(blur, context.texture("blurred_x"))
        self.blur_y = context.fullscreen(blur, context.texture("blurred"))
        self.upsample = context.fullscreen(context.program("fullscreen.vert", "depth_upsample.frag"),
                                      context.output("out"))
        rng = np.random.default_rng(SEED)
        if self.params.method == "ssao":
            noise = rng.uniform(-1.0, 1.0, (NOISE_SIZE, NOISE_SIZE, 3))
            noise[..., 2] = 0.0
            kernel = np.zeros((MAX_SAMPLES, 4), np.float32)
            kernel[: self.params.samples] = hemisphere_kernel(self.params.samples, rng)
            self.main.program.set("u_kernel", kernel.tobytes())
        else:
            # slice rotation and step jitter, stratified over the tile so the blur averages
            # a full set of directions
            order = rng.permutation(NOISE_SIZE * NOISE_SIZE)
            noise = np.stack([(order + 0.5) / order.size,
                              rng.permutation(order.size) / order.size + 0.5 / order.size,
                              np.zeros(order.size)], -1).reshape(NOISE_SIZE, NOISE_SIZE, 3)
        self.noise = context.new_texture((NOISE_SIZE, NOISE_SIZE), 3,
                                    noise.astype(np.float32).tobytes(), dtype="f4")

    def execute(self, context) -> None:
        from usdrender.passes.common.screen import bind_view_space, separable_blur

        p, prog = self.params, self.main.program
        bind_view_space(prog, context)
        prog.texture("u_noise", self.noise)
        prog.uniforms(u_radius=p.radius, u_power=p.power, u_scale=self.scale)
        if p.method == "ssao":
            prog.uniforms(u_samples=p.samples, u_bias=p.bias)
        else:
            prog.uniforms(u_slices=p.slices, u_steps=p.steps)
        self.main.draw()
        separable_blur(context, self.blur_x, self.blur_y, p.blur_radius)
        up = self.upsample.program
        up.texture("u_low", context.texture("blurred"))
        up.uniforms(u_scale=self.scale, u_empty=(1.0, 1.0, 1.0, 1.0))
        bind_view_space(up, context)
        self.upsample.draw()

    def read_aov(self, name: str, context) -> np.ndarray:
        return context.read(context.output("out"))
