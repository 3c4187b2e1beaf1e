"""The screen-space shadow mask as a pass of its own (docs/lights.md, "Shadow mask"): each
shadowed light's lit fraction at every G-buffer pixel, resolved once per light from this
frame's shadow maps with the light loop's own filtering, into one layer per light. The lighting
pass with ``quality: fast`` reads one texel per shadowed light from it instead of filtering the
maps inside its light loop, where each lane reads another light's records. A pipeline need not
list it: one is added before the lighting pass, after its shadow maps; ``quality: reference``
keeps the filtering in the loop (none is added)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

from pydantic import Field

from usdrender.passes.base import Input, Output, PassParams, Reflection, RenderPass, Resource
from usdrender.passes.common.shadow_defines import shadow_defines
from usdrender.passes.gbuffer import extended_defines, gbuffer_inputs
from usdrender.scene.types import DEFAULT_CUTOFF


@dataclass(frozen=True)
class Draw:
    """One full-screen draw of the mask: its program and vertex array, the level it writes,
    the coarser level it reads (None: it filters the maps) and that level's pixels per texel;
    ``exact``: None for the filtering draw, 0 for an upsample's estimate, 1 for its lookups."""

    program: tuple
    layers: object
    coarser: object | None
    step: int
    exact: int | None = None


def _shadow_mask(ctx, programs):
    from usdrender.gpu.shadow_mask import ShadowMask  # GL, loaded when a graph is built

    return ShadowMask(ctx)


SHADOW_MASK = Resource("shadow_mask", _shadow_mask)


MaskResolution = Literal["quarter", "half", "full"]
STEPS = {"full": 0, "half": 1, "quarter": 2}  # levels below full resolution


class ShadowMaskParams(PassParams):
    cutoff: float = Field(DEFAULT_CUTOFF, gt=0.0, le=1e6, description=(
        "irradiance where a light's range ends, as the lighting pass's cutoff: the mask is "
        "resolved only where a light reaches"))
    resolution: MaskResolution = Field("quarter", description=(
        "half: the lights' shadows filtered at every other pixel and upsampled where the "
        "surface and the shadow are smooth (each other pixel filtered as at full); quarter: "
        "filtered at every fourth pixel and upsampled the same way twice, to half resolution "
        "and to full; full: filtered at every pixel"))


class ShadowMaskPass(RenderPass):
    """Resolves every shadowed light's lit fraction per G-buffer pixel (PCSS from the shadow
    maps, shadow:distance and shadow:falloff applied) into a texture array, one layer per
    light, for the lighting pass; nothing is offered when no light casts."""

    type_name = "shadow_mask"
    Params = ShadowMaskParams
    requires = ("shadows",)  # added by the lighting pass after its maps, wired to them

    def reflect(self, features=None) -> Reflection:
        if features is not None and not features.casting_lights:
            return Reflection()
        # optional only so that a pipeline without a G-buffer hears of it once, from the
        # lighting pass (which this pass is added for)
        gbuffer = [replace(port, optional=True) for port in gbuffer_inputs()]
        return Reflection(
            inputs=[*gbuffer,
                    Input("shadows", ("shadows",), description="the shadow maps to resolve")],
            outputs=[Output("mask", SHADOW_MASK, description=(
                "the lit fraction of each pixel, one layer per shadowed light"))])

    def setup(self, context) -> None:
        self.programs: dict[tuple[str, bool], tuple] = {}
        self.defines = {**extended_defines(context), **shadow_defines(context)}

    def program(self, context, fragment: str, uniform: bool, **defines: int) -> tuple:
        """``fragment`` with the records in uniform blocks (when the frame's fit) or in storage
        buffers, and its vertex array, made at the first frame that needs it."""
        key = (fragment, uniform, *defines.items())
        if key not in self.programs:
            program = context.program("fullscreen.vert", fragment,
                                      {**self.defines, "SHADOW_RECORDS_UNIFORM": int(uniform), **defines})
            self.programs[key] = (program, context.fullscreen_vao(program))
        return self.programs[key]

    def execute(self, context) -> None:
        mask = context.output("mask")
        shadows = context.input("shadows")
        steps = STEPS[self.params.resolution]
        mask.allocate(context.size, len(shadows.plan.lights), steps)
        batches = mask.batches()
        context.stats["shadow_mask"] = {"layers": mask.layers, "draws": len(batches) * (1 + 2 * steps)}
        if not batches:
            return
        uniform = shadows.records_fit_uniform
        # the lights' shadows at the coarsest level's pixels, then at each finer level the
        # estimate from the level below where it holds and the lookups where it does not
        resolve = self.program(context, "shadow_mask.frag", uniform)
        draws = [Draw(resolve, mask.levels[steps], None, 1 << steps)]
        for level in range(steps - 1, -1, -1):
            draws += [Draw(self.program(context, "shadow_mask_upsample.frag", uniform, EXACT=exact),
                           mask.levels[level], mask.levels[level + 1], 1 << level, exact)
                      for exact in (0, 1)]
        ctx = context.ctx
        context.scene.bind_storage()
        for batch in batches:
            for draw in draws:
                (program, vao), fbo = draw.program, draw.layers.target(batch)
                if draw.exact is None:
                    ctx.enable_only(ctx.NOTHING)
                elif draw.exact == 0:  # the estimate marks the texels it writes
                    fbo.clear(depth=1.0)
                    ctx.enable_only(ctx.DEPTH_TEST)
                    ctx.depth_func = "1"
                else:  # the lookups only where the estimate left the depth cleared
                    ctx.depth_func = "<"
                # units are per program: bind each program's textures before its own draw
                self.bind(program, context, shadows, uniform)
                if draw.coarser is not None:
                    program.texture("u_shadow_mask_coarse", draw.coarser.array)
                program.uniforms(u_first_record=batch.start, u_records=len(batch), u_step=draw.step)
                vao.render(vertices=3)
        ctx.enable_only(ctx.NOTHING)
        ctx.viewport = (0, 0, *context.size)

    def bind(self, program, context, shadows, uniform: bool) -> None:
        from usdrender.passes.lighting import bind_gbuffer

        bind_gbuffer(program, context)
        shadows.bind(program, uniform)
        scene = context.scene
        program.uniforms(u_light_cutoff=self.params.cutoff, u_light_count=scene.light_count,
                         u_distant_count=scene.distant_count)
        if "u_camera_position" in program:  # the upsample's view distance
            program.set("u_camera_position", tuple(float(c) for c in context.camera.position))
