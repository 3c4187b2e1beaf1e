"""Forward rendering: one pass, every fragment loops over every light. It is the reference the
deferred path is tested against and the baseline it has to beat."""

from __future__ import annotations

import numpy as np

from usdrender.gpu.conventions import CLEAR_DEPTH, DEPTH_FUNC
from usdrender.passes.base import AovSpec, Output, Reflection, TextureFormat
from usdrender.passes.common.material_programs import MaterialPrograms
from usdrender.passes.gbuffer import DEPTH_AOVS, depth_aov
from usdrender.passes.lighting import (
    DOME_BACKGROUND,
    HDR,
    ShadesLights,
    ShadingParams,
    apply_shading_uniforms,
    light_inputs,
    light_loop_defines,
)


class ForwardParams(ShadingParams):
    dome_background: bool = DOME_BACKGROUND  # as lighting's


class ForwardPass(ShadesLights):
    """Forward shading: every opaque fragment loops over every light with the same BRDF and
    light code as the deferred path (the reference deferred is tested against)."""

    type_name = "forward"
    renders_scene = True
    Params = ForwardParams

    def reflect(self, features=None) -> Reflection:
        return Reflection(
            inputs=light_inputs(),
            outputs=[Output("out", HDR, primary=True, alias="lighting",
                            description="scene-linear HDR result"),
                     Output("depth", TextureFormat(1, "f4", depth=True), alias="forward.depth",
                            description="depth of the opaque surfaces")],
            aovs=[AovSpec("lighting", ("R", "G", "B", "A"), "colour", sources=("lighting",),
                          description="scene-linear result of the lighting pass, A = coverage"),
                  *DEPTH_AOVS])

    def setup(self, context) -> None:
        defines = light_loop_defines(self.params, context)
        self.programs = MaterialPrograms("forward.frag", defines)
        self.fbo = context.framebuffer([context.output("out")], context.output("depth"))
        self.background = None
        if self.params.dome_background:
            from usdrender.passes.common.dome_background import DomeBackground

            self.background = DomeBackground(context)

    def execute(self, context) -> None:
        ctx = context.ctx
        self.fbo.use()
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=CLEAR_DEPTH)
        if self.background:
            self.background.draw(context)
        ctx.enable_only(ctx.DEPTH_TEST)
        ctx.depth_func = DEPTH_FUNC
        opaque = context.features.transparent_opaque

        def prepare(program) -> None:
            apply_shading_uniforms(program, self.params, context)
            program.set("u_transparent_opaque", opaque)

        self.programs.draw(context, prepare, opaque_only=not opaque)
        ctx.disable(ctx.DEPTH_TEST)

    def read_aov(self, name: str, context) -> np.ndarray:
        if name in ("depth", "position"):
            return depth_aov(name, context, context.output("depth"))
        return context.read(context.output("out"))
