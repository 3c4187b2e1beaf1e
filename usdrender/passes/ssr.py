"""Screen-space reflections over the lit image (McGuire & Mara 2014 DDA); see shaders/ssr.frag.
Writes the reflection colour and hit mask (the ssr AOV) and the HDR image with reflections."""

from __future__ import annotations

import moderngl
from pydantic import Field

from usdrender.gpu.shaders import program
from usdrender.passes.base import (
    Aov,
    Frame,
    PassParams,
    RenderPass,
    ResourceDesc,
    set_uniform,
    shading_defines,
)
from usdrender.passes.gbuffer import EXTENDED, bind_extended
from usdrender.passes.screen import bind_view_space, upsample_by_depth


class SsrPass(RenderPass):
    type_name = "ssr"

    class Params(PassParams):
        max_distance: float = Field(20.0, gt=0.0, le=1e6, description="world units along the ray")
        thickness: float = Field(0.3, gt=0.0, le=1e3, description="assumed depth of surfaces")
        max_steps: int = Field(128, ge=1, le=4096)
        stride: float = Field(1.0, ge=1.0, le=64.0, description="traced texels per step, jittered")
        refine_steps: int = Field(4, ge=0, le=16, description="binary refinement after a hit")
        edge_fade: float = Field(0.1, ge=0.0, le=0.5, description="fraction of the screen")
        max_roughness: float = Field(0.6, gt=0.0, le=1.0, description="no reflection above")
        half_resolution: bool = Field(True, description="trace at half resolution, upsample by depth")
        source: str = Field("lighting", description="HDR image to reflect and add to")

    def inputs(self) -> list[str]:
        return ["gbuffer.depth", "gbuffer.normal_material", "gbuffer.albedo_roughness",
                self.params.source]

    def outputs(self) -> list[ResourceDesc]:
        return [ResourceDesc("hdr.ssr", 4, "f2")]

    def aovs(self) -> dict[str, str]:
        return {"ssr": "R G B hit: reflected colour at the ray's hit, and the hit mask"}

    def setup(self, frame: Frame) -> None:
        ctx = frame.ctx
        self.scale = 2 if self.params.half_resolution else 1
        size = (-(-frame.width // self.scale), -(-frame.height // self.scale))
        self.trace_colour = ctx.texture(size, 4, dtype="f2")
        self.trace = program(ctx, "fullscreen.vert", "ssr.frag")
        defines = shading_defines("preview_surface")
        if EXTENDED[0].name in frame.textures:
            defines["EXTENDED_GBUFFER"] = 1
        self.composite = program(ctx, "fullscreen.vert", "ssr_composite.frag", defines)
        self.trace_vao = ctx.vertex_array(self.trace, [])
        self.composite_vao = ctx.vertex_array(self.composite, [])
        self.trace_fbo = ctx.framebuffer(color_attachments=[self.trace_colour])
        self.fbo = ctx.framebuffer(color_attachments=[frame.textures["hdr.ssr"]])
        self.source_fbo = ctx.framebuffer(color_attachments=[frame.textures[self.params.source]])
        self.upsample = program(ctx, "fullscreen.vert", "depth_upsample.frag")

    def _bind(self, prog, frame: Frame) -> int:
        unit = bind_view_space(prog, frame)
        frame.textures["gbuffer.albedo_roughness"].use(unit)
        frame.textures[self.params.source].use(unit + 1)
        set_uniform(prog, "u_albedo_roughness", unit)
        set_uniform(prog, "u_source", unit + 1)
        set_uniform(prog, "u_scale", self.scale)
        set_uniform(prog, "u_max_roughness", self.params.max_roughness)
        return unit + 2

    def execute(self, frame: Frame) -> None:
        p, prog, ctx = self.params, self.trace, frame.ctx
        self._bind(prog, frame)
        for name, value in (("u_near", frame.camera.near), ("u_max_distance", p.max_distance),
                            ("u_thickness", p.thickness), ("u_stride", p.stride * self.scale),
                            ("u_max_steps", p.max_steps), ("u_refine_steps", p.refine_steps),
                            ("u_edge_fade", p.edge_fade)):
            set_uniform(prog, name, value)
        ctx.enable_only(moderngl.NOTHING)
        self.trace_fbo.use()
        ctx.viewport = (0, 0, *self.trace_colour.size)
        self.trace_vao.render(vertices=3)
        ctx.copy_framebuffer(self.fbo, self.source_fbo)  # the composite adds onto the source
        unit = self._bind(self.composite, frame)
        self.trace_colour.use(unit)
        set_uniform(self.composite, "u_trace", unit)
        bind_extended(self.composite, frame, unit + 1)
        frame.scene.dome.bind(self.composite)  # the domes' reflection a hit replaces
        frame.scene.bind_storage()
        self.fbo.use()
        ctx.viewport = (0, 0, frame.width, frame.height)
        ctx.enable_only(moderngl.BLEND)
        ctx.blend_func = moderngl.ONE, moderngl.ONE
        self.composite_vao.render(vertices=3)
        ctx.enable_only(moderngl.NOTHING)

    def read_aov(self, name: str, frame: Frame) -> Aov:
        """The traced colour and hit mask at full resolution, upsampled by depth as the
        composite reads them."""
        pixels = upsample_by_depth(frame, self.upsample, self.trace_colour, self.scale, (0.0,) * 4)
        pixels[..., 3] = pixels[..., 3] > 0.0  # alpha holds the fades; the AOV is the hit mask
        return Aov(name, pixels, ("R", "G", "B", "hit"))
