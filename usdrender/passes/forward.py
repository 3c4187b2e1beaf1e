"""Forward rendering: one pass, every fragment loops over every light. It is the reference the
deferred path is tested against and the baseline it has to beat."""

from __future__ import annotations

import numpy as np

from usdrender.gpu.conventions import CLEAR_DEPTH, DEPTH_FUNC
from usdrender.passes.base import AovSpec, Output, Reflection, TextureFormat
from usdrender.passes.common.aov_splits import FLOAT_HDR, AovSplits, split_aovs
from usdrender.passes.common.material_programs import MaterialPrograms
from usdrender.passes.gbuffer import DEPTH_AOVS, depth_aov
from usdrender.passes.lighting import (
    DOME_BACKGROUND,
    HDR,
    INDIRECT_AOV,
    LIGHT_GROUPS,
    LightGroupMode,
    ShadesLights,
    ShadingParams,
    apply_shading_uniforms,
    asked_splits,
    light_inputs,
    light_loop_defines,
)


class ForwardParams(ShadingParams):
    dome_background: bool = DOME_BACKGROUND  # as lighting's
    light_groups: LightGroupMode = LIGHT_GROUPS


class ForwardPass(ShadesLights):
    """Forward shading: every opaque fragment loops over every light with the same BRDF and
    light code as the deferred path (the reference deferred is tested against)."""

    type_name = "forward"
    renders_scene = True
    Params = ForwardParams

    def reflect(self, features=None) -> Reflection:
        splits = asked_splits(self.params, features)
        return Reflection(
            inputs=light_inputs(),
            outputs=[Output("out", HDR if splits is None else FLOAT_HDR, primary=True,
                            alias="lighting", description="scene-linear HDR result"),
                     Output("depth", TextureFormat(1, "f4", depth=True), alias="forward.depth",
                            description="depth of the opaque surfaces")],
            aovs=[AovSpec("lighting", ("R", "G", "B", "A"), "colour", sources=("lighting",),
                          description="scene-linear result of the lighting pass, A = coverage"),
                  *DEPTH_AOVS, *split_aovs(features, self.params.light_groups == "per_light"),
                  INDIRECT_AOV],
            internal=splits.internal() if splits is not None else {})

    def setup(self, context) -> None:
        defines = light_loop_defines(self.params, context)
        self.splits = asked_splits(self.params, context.features)
        self.group_buffer = None
        # one draw of the scene, or one per batch of light groups when the split AOVs are asked for
        self.draws = [self._draw(context, defines, batch)
                      for batch in (self.splits.batches if self.splits else [None])]
        self.programs, self.fbo, self.background = self.draws[0][:3]
        self.indirect_aov = None  # (programs, target, framebuffer), made at the AOV's first read
        self.defines = defines

    def _draw(self, context, defines: dict[str, object], batch: range | None):
        """(material programs, framebuffer, dome background, light groups) of one draw."""
        split = AovSplits.defines(batch) if batch is not None else {}
        targets = [context.output("out"), *(self.splits.targets(context, batch) if batch is not None else [])]
        background = None
        if self.params.dome_background:
            from usdrender.passes.common.dome_background import DomeBackground

            background = DomeBackground(context, split)
        return (MaterialPrograms("forward.frag", {**defines, **split}),
                context.framebuffer(targets, context.output("depth")), background, batch)

    def execute(self, context) -> None:
        if self.splits is not None:
            self.group_buffer = self.splits.upload(context, self.group_buffer)
        for programs, fbo, background, batch in self.draws:
            self.draw(context, programs, fbo, background, batch)

    def draw(self, context, programs, fbo, background, batch: range | None) -> None:
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=CLEAR_DEPTH)
        if background:
            if batch is not None:
                self.splits.bind(background.program, batch, self.group_buffer)
            background.draw(context)
        self.draw_opaque(context, programs, batch)

    def draw_opaque(self, context, programs, batch: range | None = None) -> None:
        """Draw the opaque surfaces (all, where the pipeline draws transparent ones opaque)
        with ``programs``, the depth test on; ``batch``: the light groups the draw splits."""
        ctx = context.ctx
        ctx.enable_only(ctx.DEPTH_TEST)
        ctx.depth_func = DEPTH_FUNC
        opaque = context.features.transparent_opaque

        def prepare(program) -> None:
            apply_shading_uniforms(program, self.params, context)
            program.set("u_transparent_opaque", opaque)
            if batch is not None:
                self.splits.bind(program, batch, self.group_buffer)

        programs.draw(context, prepare, opaque_only=not opaque)
        ctx.disable(ctx.DEPTH_TEST)

    def read_aov(self, name: str, context) -> np.ndarray:
        if name in ("depth", "position"):
            return depth_aov(name, context, context.output("depth"))
        if name == "indirect":
            return self.indirect_image(context)
        split = self.splits.read(name, context) if self.splits is not None else None
        return split if split is not None else context.read(context.output("out"))

    def indirect_image(self, context) -> np.ndarray:
        """The indirect AOV: the scene drawn again with the term forward.frag added alone (0
        where no virtual point lights are wired), into a float target of its own."""
        if context.input("indirect_maps") is None:
            return np.zeros((*context.size[::-1], 3), np.float32)
        if self.indirect_aov is None:
            from usdrender.gpu.depth import float_depth_texture  # GL, loaded when drawn

            target = context.new_texture(context.size, 4, dtype="f4")
            depth = context.own(float_depth_texture(context.ctx, context.size))
            self.indirect_aov = (MaterialPrograms("indirect_forward.frag", self.defines), target,
                                 context.framebuffer([target], depth))
        programs, target, fbo = self.indirect_aov
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=CLEAR_DEPTH)
        self.draw_opaque(context, programs)
        return context.read(target)[..., :3]
