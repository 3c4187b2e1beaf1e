"""The lighting pass's light loop at half rate (docs/lights.md, "Shading rate"), as the shadow
mask resolves its levels: the loop at every other pixel in x and y, writing its diffuse light
without the albedo and its specular light apart; each sample's second differences and, per
set of samples a pixel mixes, whether they lie on one surface with one set of shading inputs
and a smooth light; a full-resolution draw that takes the samples' bilinear mix times the
pixel's own albedo where they hold and the pixel is on their surface, and shades the rest of
the pixel (emission, the ambient, the domes, the indirect light) there; and the full loop, the
pass's own program, behind an early depth test for the other pixels (llvmpipe skips the 4 x 4
blocks that need nothing)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from usdrender.passes.base import TextureFormat

# at half rate texel q holds pixel 2 q's (TextureFormat rounds up: every even pixel has one);
# the parts are filtered linearly (a pixel's weights are 0 or 1/2: its samples' mix exactly)
RATE_TEXTURES = {"light_diffuse": TextureFormat(4, "f2", scale=2, linear=True),
                 "light_specular": TextureFormat(4, "f2", scale=2, linear=True),
                 "light_curvature": TextureFormat(1, "f2", scale=2),
                 "light_cells": TextureFormat(4, "f1", scale=2),
                 "light_estimated": TextureFormat(1, "f4", depth=True)}


@dataclass
class HalfRate:
    """One shading draw's half-rate programs and targets: ``parts`` the draw's program with
    LIGHT_PARTS (its tile-list variant: LightingPass.unrefined) and its targets
    (``parts_fbo``), the samples' ``curvature`` and ``cells`` draws, the ``estimate``'s program
    and vertex array, and ``fbo``: the output with the depth that marks the estimated pixels."""

    parts: object
    parts_fbo: object
    curvature: object
    cells: object
    estimate: object
    estimate_vao: object
    fbo: object

    @classmethod
    def make(cls, context, defines: dict[str, object], parts,
             estimate_defines: dict[str, object] | None = None) -> HalfRate:
        """``estimate_defines``: the estimate's own (it shades the domes: DOME_SPECULAR_OUT)."""
        def half_rate_draw(fragment: str, *targets: str):
            return context.fullscreen(context.program("fullscreen.vert", fragment, defines),
                                      *map(context.texture, targets))

        estimate = context.program("fullscreen.vert", "lighting_upsample.frag",
                                   {**defines, **(estimate_defines or {})})
        halves = [context.texture("light_diffuse"), context.texture("light_specular")]
        return cls(parts, context.framebuffer(halves),
                   half_rate_draw("lighting_curvature.frag", "light_curvature"),
                   half_rate_draw("lighting_cells.frag", "light_cells"),
                   estimate, context.fullscreen_vao(estimate),
                   context.framebuffer([context.output("out")], context.texture("light_estimated")))

    def bind_rate_textures(self, program, context) -> None:
        """The half-rate textures a program reads (each program declares what it reads)."""
        for name in ("light_diffuse", "light_specular", "light_curvature", "light_cells"):
            if f"u_{name}" in program:
                program.texture(f"u_{name}", context.texture(name))

    def draw_smoothness(self, context, bind: Callable[[object], None]) -> None:
        """The samples' second differences, then which sets of them hold, from the parts just
        drawn; ``bind`` binds a program's G-buffer and shading uniforms."""
        ctx = context.ctx
        for draw in (self.curvature, self.cells):
            bind(draw.program)
            self.bind_rate_textures(draw.program, context)
            ctx.enable_only(ctx.NOTHING)
            context.scene.bind_storage()
            draw.draw()

    def draw_estimate(self, context, bind: Callable[[object], None]) -> None:
        """The estimate where it holds, writing a depth with each pixel it takes (the full
        loop's test then fails there)."""
        bind(self.estimate)
        self.bind_rate_textures(self.estimate, context)
        self.fbo.depth_mask = True
        self.fbo.use()
        self.fbo.clear(depth=1.0)
        ctx = context.ctx
        ctx.enable_only(ctx.DEPTH_TEST)
        ctx.depth_func = "1"
        context.scene.bind_storage()
        self.estimate_vao.render(vertices=3)

    def begin_rest(self, context) -> None:
        """The full loop only where the estimate left the depth cleared (which it keeps)."""
        self.fbo.use()
        self.fbo.depth_mask = False
        ctx = context.ctx
        ctx.enable_only(ctx.DEPTH_TEST)
        ctx.depth_func = "<"
