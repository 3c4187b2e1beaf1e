"""The lecture's forward renderer: one pass, every fragment loops over every light. Kept as
the reference for the deferred path and the baseline to beat."""

from __future__ import annotations

import numpy as np

from usdrender.gpu.conventions import CLEAR_DEPTH, DEPTH_FUNC
from usdrender.passes.base import AovSpec, Output, Reflection, RenderPass, TextureFormat, shading_defines
from usdrender.passes.gbuffer import DEPTH_AOVS, depth_aov
from usdrender.passes.lighting import (
    DOME_BACKGROUND,
    HDR,
    ShadingParams,
    apply_shading_uniforms,
    prepare_shadows,
    shadow_defines,
)


class ForwardParams(ShadingParams):
    dome_background: bool = DOME_BACKGROUND  # as lighting's


class ForwardPass(RenderPass):
    """Forward shading: every opaque fragment loops over every light with the same BRDF and
    light code as the deferred path (the reference deferred is tested against)."""

    type_name = "forward"
    renders_scene = True
    Params = ForwardParams

    def reflect(self, features=None) -> Reflection:
        return Reflection(
            outputs=[Output("out", HDR, primary=True, alias="lighting",
                            description="scene-linear HDR result"),
                     Output("depth", TextureFormat(1, "f4", depth=True), alias="forward.depth",
                            description="depth of the opaque surfaces")],
            aovs=[AovSpec("lighting", ("R", "G", "B", "A"), "colour", sources=("lighting",),
                          description="scene-linear result of the lighting pass, A = coverage"),
                  *DEPTH_AOVS])

    def setup(self, io) -> None:
        defines = {**shading_defines(self.params.shading_model), **shadow_defines(self.params, io)}
        self.program, self.vao, self.graph_cases = io.material_program("forward.frag", defines)
        self.fbo = io.framebuffer([io.output("out")], io.output("depth"))
        self.background = None
        if self.params.dome_background:
            from usdrender.gpu.dome_background import DomeBackground

            self.background = DomeBackground(io)

    def execute(self, io) -> None:
        ctx = io.ctx
        prepare_shadows(self.params, io)
        self.fbo.use()
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=CLEAR_DEPTH)
        if self.background:
            self.background.draw(io)
        io.stats["dome"] = io.scene.dome.stats
        ctx.enable_only(ctx.DEPTH_TEST)
        ctx.depth_func = DEPTH_FUNC
        apply_shading_uniforms(self.program, self.params, io)
        self.program.set("u_transparent_opaque", io.scene.transparent_opaque)
        io.scene.graphs.check(self.graph_cases)
        io.draw_scene(self.program, self.vao)
        ctx.disable(ctx.DEPTH_TEST)

    def read_aov(self, name: str, io) -> np.ndarray:
        if name in ("depth", "position"):
            return depth_aov(name, io, io.output("depth"))
        return io.read(io.output("out"))
