"""The seed's forward renderer: one pass, every fragment loops over every light. Kept as the
reference for the deferred path and the baseline to beat."""

from __future__ import annotations

import moderngl

from usdrender.gpu.depth import CLEAR_DEPTH, DEPTH_FUNC
from usdrender.gpu.shaders import program
from usdrender.passes.base import (
    Aov,
    Frame,
    RenderPass,
    ResourceDesc,
    draw_scene,
    set_uniform,
    shading_defines,
)
from usdrender.passes.gbuffer import depth_aov
from usdrender.passes.lighting import ShadingParams, apply_shading_uniforms, hdr_aov


class ForwardPass(RenderPass):
    type_name = "forward"
    Params = ShadingParams

    def outputs(self) -> list[ResourceDesc]:
        return [ResourceDesc("lighting", 4, "f2"), ResourceDesc("forward.depth", 1, "f4", depth=True)]

    def aovs(self) -> dict[str, str]:
        return {"lighting": "R G B A: scene-linear forward-shaded image, A = coverage",
                "depth": "Z: camera-space depth, float",
                "position": "P.x P.y P.z: world-space position, float"}

    def setup(self, frame: Frame) -> None:
        self.program = program(frame.ctx, "geometry.vert", "forward.frag",
                               shading_defines(self.params.shading_model),
                               includes=frame.scene.shader_includes)
        self.vao = frame.scene.vertex_array(self.program)
        self.fbo = frame.ctx.framebuffer(color_attachments=[frame.textures["lighting"]],
                                         depth_attachment=frame.textures["forward.depth"])

    def execute(self, frame: Frame) -> None:
        self.fbo.use()
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=CLEAR_DEPTH)
        frame.ctx.enable_only(moderngl.DEPTH_TEST)
        frame.ctx.depth_func = DEPTH_FUNC
        apply_shading_uniforms(self.program, self.params, frame)
        set_uniform(self.program, "u_transparent_opaque", frame.scene.transparent_opaque)
        draw_scene(frame, self.vao)
        frame.ctx.disable(moderngl.DEPTH_TEST)

    def read_aov(self, name: str, frame: Frame) -> Aov:
        if name in ("depth", "position"):
            return depth_aov(name, frame, "forward.depth")
        return hdr_aov(name, frame, "lighting")
