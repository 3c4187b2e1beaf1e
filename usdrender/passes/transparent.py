"""Forward transparency over the deferred result (the lecture's hybrid): objects whose
material has opacity < 1 and no opacityThreshold are drawn after lighting, sorted back to
front per object, lit by the same BRDF and lights, depth-tested against the opaque depth
without writing it, and blended premultiplied over a copy of the HDR image."""

from __future__ import annotations

import numpy as np

from usdrender import log
from usdrender.gpu.conventions import DEPTH_FUNC
from usdrender.passes.base import (
    AovSpec,
    Input,
    Output,
    Reflection,
    RenderPass,
    shading_defines,
)
from usdrender.passes.lighting import (
    HDR,
    ShadingParams,
    apply_shading_uniforms,
    prepare_shadows,
    shadow_defines,
)


def is_transparent(material) -> bool:
    """Python twin of is_transparent() in shaders/common/opacity.glsl."""
    return material.opacity_threshold <= 0.0 and (material.opacity < 1.0 or
                                                  material.per_pixel("opacity"))


def opaque_fallback(passes, scene) -> bool:
    """Whether a pipeline of ``passes`` (PassSpecs or RenderPasses) must draw transparent
    materials opaque: it has no transparent pass, which would be the only one to draw them.
    Warns once with how many prims that concerns and the first."""
    if any(p.type_name == TransparentPass.type_name for p in passes):
        return False
    prims = [m.path for m in scene.meshes
             if any(is_transparent(scene.materials[g.material]) for g in m.groups)]
    if prims:
        log.warn(f"{len(prims)} prim(s) with transparent materials drawn opaque: the pipeline has no "
                 f"transparent pass (first: {prims[0]})")
    return True


def transparent_commands(scene, owners: list[tuple[int, int]]) -> list[int]:
    """Draw commands (mesh groups) the G-buffer skips."""
    return [c for c, (mesh, group) in enumerate(owners)
            if is_transparent(scene.materials[scene.meshes[mesh].groups[group].material])]


def back_to_front(scene, commands: list[int], owners: list[tuple[int, int]],
                  view: np.ndarray) -> list[int]:
    """Commands ordered by the view depth of their mesh's bounding-box centre (averaged over
    its instances), farthest first (camera space looks down -z)."""
    depths = []
    for c in commands:
        mesh = scene.meshes[owners[c][0]]
        lo, hi = mesh.positions.min(axis=0), mesh.positions.max(axis=0)
        centre = np.append((lo + hi) / 2.0, 1.0) @ mesh.instances  # (N, 4)
        depths.append(float((centre @ view.T)[:, 2].mean()))
    return [commands[k] for k in np.argsort(depths, kind="stable")]


class TransparentPass(RenderPass):
    """Draws surfaces with opacity < 1 forward, back to front, over the HDR image, lit by the
    same lights and BRDF, depth-tested against the opaque depth."""

    type_name = "transparent"
    Params = ShadingParams

    def reflect(self, features=None) -> Reflection:
        return Reflection(
            inputs=[Input("source", description="HDR image to blend over"),
                    Input("depth", ("gbuffer.depth", "forward.depth"),
                          description="opaque depth to test against")],
            outputs=[Output("out", HDR, primary=True, alias="hdr.transparent",
                            description="the HDR image with transparent surfaces blended in")],
            aovs=[AovSpec("transparent", ("R", "G", "B", "A"), "colour",
                          description="HDR after transparency")])

    def setup(self, io) -> None:
        defines = {**shading_defines(self.params.shading_model), **shadow_defines(self.params, io)}
        self.program, self.vao, self.graph_cases = io.material_program("transparent.frag", defines)
        self.source_fbo = io.framebuffer([io.input("source")])
        self.fbo = io.framebuffer([io.output("out")], io.input("depth"))
        self.order: list[int] = []

    def _sort(self, io) -> None:
        """Back-to-front order for this frame's camera (cheap: transparent objects are few)."""
        gpu = io.scene
        owners = gpu.command_owners
        self.order = back_to_front(gpu.scene, transparent_commands(gpu.scene, owners), owners,
                                   io.camera.view)
        io.stats["transparent_objects"] = len(self.order)

    def execute(self, io) -> None:
        ctx = io.ctx
        ctx.copy_framebuffer(self.fbo, self.source_fbo)
        self._sort(io)
        if not self.order:
            return
        prepare_shadows(self.params, io)
        self.fbo.use()
        ctx.enable_only(ctx.DEPTH_TEST | ctx.BLEND)
        ctx.depth_func = DEPTH_FUNC
        self.fbo.depth_mask = False
        ctx.blend_func = ctx.ONE, ctx.ONE_MINUS_SRC_ALPHA
        apply_shading_uniforms(self.program, self.params, io)
        io.scene.graphs.check(self.graph_cases)
        io.draw_scene(self.program, self.vao, commands=self.order)
        self.fbo.depth_mask = True
        ctx.enable_only(ctx.NOTHING)

    def read_aov(self, name: str, io) -> np.ndarray:
        return io.read(io.output("out"))
