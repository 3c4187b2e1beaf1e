"""Forward transparency over the deferred result (the seed's hybrid): objects whose material
has opacity < 1 and no opacityThreshold are drawn after lighting, sorted back to front per
object, lit by the same BRDF and lights, depth-tested against the opaque depth without
writing it, and blended premultiplied over a copy of the HDR image."""

from __future__ import annotations

import moderngl
import numpy as np
from pydantic import Field

from usdrender import log
from usdrender.gpu.depth import DEPTH_FUNC
from usdrender.gpu.shaders import program
from usdrender.passes.base import Aov, Frame, RenderPass, ResourceDesc, draw_scene, shading_defines
from usdrender.passes.lighting import ShadingParams, apply_shading_uniforms, hdr_aov
from usdrender.scene import Scene


def is_transparent(material) -> bool:
    """Python twin of is_transparent() in shaders/common/opacity.glsl."""
    return material.opacity_threshold <= 0.0 and (material.opacity < 1.0 or
                                                  material.per_pixel("opacity"))


def opaque_fallback(passes, scene: Scene) -> bool:
    """Whether a pipeline of ``passes`` must draw transparent materials opaque: it has no
    transparent pass, which would be the only one to draw them. Warns once with how many prims
    that concerns and the first."""
    if any(p.type_name == TransparentPass.type_name for p in passes):
        return False
    prims = [m.path for m in scene.meshes
             if any(is_transparent(scene.materials[g.material]) for g in m.groups)]
    if prims:
        log.warn(f"{len(prims)} prim(s) with transparent materials drawn opaque: the pipeline has no "
                 f"transparent pass (first: {prims[0]})")
    return True


def transparent_commands(scene: Scene, owners: list[tuple[int, int]]) -> list[int]:
    """Draw commands (mesh groups) the G-buffer skips."""
    return [c for c, (mesh, group) in enumerate(owners)
            if is_transparent(scene.materials[scene.meshes[mesh].groups[group].material])]


def back_to_front(scene: Scene, commands: list[int], owners: list[tuple[int, int]],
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


class TransparentParams(ShadingParams):
    source: str = Field("hdr.ssr", description="HDR image to blend over")
    depth: str = Field("gbuffer.depth", description="opaque depth to test against")


class TransparentPass(RenderPass):
    type_name = "transparent"
    Params = TransparentParams

    def inputs(self) -> list[str]:
        return [self.params.source, self.params.depth]

    def outputs(self) -> list[ResourceDesc]:
        return [ResourceDesc("hdr.transparent", 4, "f2")]

    def aovs(self) -> dict[str, str]:
        return {"transparent": "R G B A: the HDR image with transparent surfaces blended in"}

    def setup(self, frame: Frame) -> None:
        ctx = frame.ctx
        self.program = program(ctx, "geometry.vert", "transparent.frag",
                               shading_defines(self.params.shading_model),
                               includes=frame.scene.shader_includes)
        self.vao = frame.scene.vertex_array(self.program)
        self.source_fbo = ctx.framebuffer(color_attachments=[frame.textures[self.params.source]])
        self.fbo = ctx.framebuffer(color_attachments=[frame.textures["hdr.transparent"]],
                                   depth_attachment=frame.textures[self.params.depth])
        self.order: list[int] = []
        self.count = 0

    def _sort(self, frame: Frame) -> None:
        """Back-to-front order for this frame's camera (cheap: transparent objects are few)."""
        gpu = frame.scene
        owners = gpu.command_owners
        self.order = back_to_front(gpu.scene, transparent_commands(gpu.scene, owners), owners,
                                   frame.camera.view)
        self.count = len(self.order)
        frame.stats["transparent_objects"] = self.count

    def execute(self, frame: Frame) -> None:
        ctx = frame.ctx
        ctx.copy_framebuffer(self.fbo, self.source_fbo)
        self._sort(frame)
        if not self.count:
            return
        self.fbo.use()
        ctx.enable_only(moderngl.DEPTH_TEST | moderngl.BLEND)
        ctx.depth_func = DEPTH_FUNC
        self.fbo.depth_mask = False
        ctx.blend_func = moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
        apply_shading_uniforms(self.program, self.params, frame)
        draw_scene(frame, self.vao, commands=self.order)
        self.fbo.depth_mask = True
        ctx.enable_only(moderngl.NOTHING)

    def read_aov(self, name: str, frame: Frame) -> Aov:
        return hdr_aov(name, frame, "hdr.transparent")
