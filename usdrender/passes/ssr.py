"""Screen-space reflections over the lit image (McGuire & Mara 2014 DDA); see shaders/ssr.frag.
Writes the reflection colour and hit mask (the ssr AOV) and the HDR image with reflections."""

from __future__ import annotations

import numpy as np
from pydantic import Field

from usdrender.passes.base import (
    AovSpec,
    Input,
    Output,
    PassParams,
    Reflection,
    RenderPass,
    TextureFormat,
    shading_defines,
)
from usdrender.passes.gbuffer import bind_extended, extended_defines, gbuffer_inputs
from usdrender.passes.lighting import (
    DOME_SPECULAR,
    HDR,
    RESOLVED_INPUT,
    bind_dome_visibility,
    dome_occlusion_defines,
)


class SsrPass(RenderPass):
    """Screen-space reflections: each pixel's mirror ray traced over the depth buffer with
    McGuire & Mara's DDA, weighted by the material's Fresnel and roughness, added to the HDR
    image."""

    type_name = "ssr"
    requires = ("dome",)

    class Params(PassParams):
        max_distance: float = Field(20.0, gt=0.0, le=1e6, description="world units along the ray")
        thickness: float = Field(0.3, gt=0.0, le=1e3, description="assumed depth of surfaces")
        max_steps: int = Field(128, ge=1, le=4096, description="DDA steps per ray")
        stride: float = Field(1.0, ge=1.0, le=64.0, description="traced texels per step, jittered")
        refine_steps: int = Field(4, ge=0, le=16, description="binary refinement after a hit")
        edge_fade: float = Field(0.1, ge=0.0, le=0.5, description="fraction of the screen")
        max_roughness: float = Field(0.6, gt=0.0, le=1.0, description="no reflection above")
        half_resolution: bool = Field(True, description="trace at half resolution, upsample by depth")
        filter_radius: int = Field(2, ge=0, le=4, description=(
            "trace texels each side whose hits a pixel averages (depth- and normal-aware, wider "
            "with roughness), so hits and misses blend instead of stair-stepping; 0: nearest four"))

    @property
    def scale(self) -> int:
        return 2 if self.params.half_resolution else 1

    def reflect(self, features=None) -> Reflection:
        return Reflection(
            inputs=[*gbuffer_inputs(), Input("source", description="HDR image to reflect and add to"),
                    Input("dome", ("dome",), description="the DomeLights' maps, whose reflection "
                          "a hit replaces (a dome pass, added when the pipeline has none)"),
                    # the occlusion the lighting pass applied to that reflection
                    Input("dome_visibility", ("dome_visibility",), optional=True, description=(
                        "the domes' visibility maps, where the lighting pass occludes its domes")),
                    RESOLVED_INPUT,
                    Input(DOME_SPECULAR, (DOME_SPECULAR,), optional=True, description=(
                        "the domes' reflection as the lighting pass added it, which a hit "
                        "replaces; unbound (no dome, or a shading pass that does not write it), "
                        "it is evaluated again here, a sharp lobe's ray marched again"))],
            outputs=[Output("out", HDR, primary=True, alias="hdr.ssr",
                            description="the HDR image with reflections added")],
            internal={"trace": TextureFormat(4, "f2", scale=self.scale)},
            aovs=[AovSpec("ssr", ("R", "G", "B", "hit"), "colour",
                          description="reflected colour at each ray's hit, and the hit mask")])

    def setup(self, context) -> None:
        self.trace = context.fullscreen(context.program("fullscreen.vert", "ssr.frag"),
                                        context.texture("trace"))
        # the domes' reflection the lighting pass wrote, else evaluated again here
        self.written = context.input(DOME_SPECULAR) is not None
        defines = {**shading_defines("preview_surface"), **extended_defines(context),
                   **({"DOME_SPECULAR_IN": 1} if self.written else dome_occlusion_defines(context))}
        self.composite = context.program("fullscreen.vert", "ssr_composite.frag", defines)
        self.composite_vao = context.fullscreen_vao(self.composite)
        self.fbo = context.framebuffer([context.output("out")])
        self.source_fbo = context.framebuffer([context.input("source")])
        self.upsample = context.program("fullscreen.vert", "depth_upsample.frag")

    def _bind(self, prog, context) -> None:
        from usdrender.passes.common.screen import bind_view_space

        bind_view_space(prog, context)
        prog.texture("u_albedo_roughness", context.input("albedo_roughness"))
        prog.uniforms(u_scale=self.scale, u_max_roughness=self.params.max_roughness)

    def execute(self, context) -> None:
        p, prog, ctx = self.params, self.trace.program, context.ctx
        self._bind(prog, context)
        prog.texture("u_source", context.input("source"))
        prog.uniforms(u_near=context.camera.near, u_max_distance=p.max_distance,
                      u_thickness=p.thickness, u_stride=p.stride * self.scale,
                      u_max_steps=p.max_steps, u_refine_steps=p.refine_steps,
                      u_edge_fade=p.edge_fade)
        self.trace.draw()
        ctx.copy_framebuffer(self.fbo, self.source_fbo)  # the composite adds onto the source
        self._bind(self.composite, context)
        self.composite.textures(u_trace=context.texture("trace"), u_source=context.input("source"))
        self.composite.set("u_filter_radius", p.filter_radius)
        bind_extended(self.composite, context)
        if self.written:  # the domes' reflection a hit replaces, as the lighting pass added it
            self.composite.texture("u_dome_specular", context.input(DOME_SPECULAR))
        else:  # evaluated again: the domes' maps, occluded as far as the lighting pass did
            context.input("dome").bind(self.composite)
            bind_dome_visibility(self.composite, context)
        context.scene.bind_storage()
        self.fbo.use()
        ctx.viewport = (0, 0, context.width, context.height)
        ctx.enable_only(ctx.BLEND)
        ctx.blend_func = ctx.ONE, ctx.ONE
        self.composite_vao.render(vertices=3)
        ctx.enable_only(ctx.NOTHING)

    def read_aov(self, name: str, context) -> np.ndarray:
        """The traced colour and hit mask at full resolution, upsampled by depth as the
        composite reads them."""
        from usdrender.passes.common.screen import upsample_by_depth

        pixels = upsample_by_depth(context, self.upsample, context.texture("trace"), self.scale, (0.0,) * 4)
        pixels[..., 3] = pixels[..., 3] > 0.0  # alpha holds the fades; the AOV is the hit mask
        return pixels
