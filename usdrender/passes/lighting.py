"""Deferred lighting from the G-buffer, in one of four modes that give the same image and
differ only in which lights each pixel visits (README "Many lights"):

- ``fullscreen``: the seed's design, one full-screen pass looping over every light;
- ``volumes``: the seed's light volumes, one instanced sphere per light (light_volumes.py);
- ``tiled``: per-tile light lists bounded by each tile's depth range (light_grid.py);
- ``clustered``: per-cluster lists, tiles times exponential depth slices (light_grid.py).

Every mode shares its BRDF, light range and falloff with the forward pass."""

from __future__ import annotations

from typing import Literal

import moderngl
import numpy as np
from pydantic import Field, field_validator

from usdrender.gpu.scene_buffers import gl_matrix
from usdrender.gpu.shaders import program
from usdrender.passes.base import (
    Aov,
    Frame,
    PassParams,
    RenderPass,
    ResourceDesc,
    fullscreen_vao,
    read_texture,
    set_uniform,
    shading_defines,
)
from usdrender.passes.gbuffer import EXTENDED, TARGETS, bind_extended
from usdrender.passes.light_grid import LightGrid
from usdrender.passes.light_volumes import LightVolumes
from usdrender.scene.lights import DEFAULT_CUTOFF

EXTENDED_UNIT = 5  # 5-7: after the G-buffer (0-2), the volume accumulation (3), occlusion (4)
ShadingModel = Literal["preview_surface", "blinn_phong"]


LightingMode = Literal["fullscreen", "volumes", "tiled", "clustered"]


class ShadingParams(PassParams):
    """Shared by the lighting and forward passes so both shade alike."""

    shading_model: ShadingModel = "preview_surface"
    shininess: float = Field(32.0, gt=0.0, le=10000.0, description="blinn_phong exponent")
    specular_strength: float = Field(0.5, ge=0.0, le=100.0, description="blinn_phong weight")
    cutoff: float = Field(DEFAULT_CUTOFF, gt=0.0, le=1e6, description=(
        "irradiance (the units of E) where a sphere light ends: its range is "
        "R = sqrt(max(I) / cutoff), with a smooth window to 0 at R"))

    ambient: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), description="radiance of a uniform dome (diffuse only, see ambient.glsl)")

    @field_validator("ambient")
    @classmethod
    def _non_negative(cls, v):
        if min(v) < 0.0:
            raise ValueError(f"each component must be >= 0, got {list(v)}")
        return v


class LightingParams(ShadingParams):
    mode: LightingMode = "tiled"
    tile_size: int = Field(16, ge=4, le=128, description="tile side in pixels (tiled, clustered)")
    slices: int = Field(16, ge=2, le=128, description="exponential depth slices (clustered)")
    occlusion: str | None = Field(None, description="AO resource (ssao) for the ambient term")


def apply_shading_uniforms(prog, params: ShadingParams, frame: Frame) -> None:
    set_uniform(prog, "u_light_count", frame.scene.light_count)
    set_uniform(prog, "u_distant_count", frame.scene.distant_count)
    set_uniform(prog, "u_light_cutoff", params.cutoff)
    set_uniform(prog, "u_shininess", params.shininess)
    set_uniform(prog, "u_specular_strength", params.specular_strength)
    set_uniform(prog, "u_camera_position", tuple(float(c) for c in frame.camera.position))
    frame.scene.bind_light_textures(prog)  # LTC tables, IES profiles, RectLight textures
    # the dome is a light too: the camera's exposure scales it like the others
    exposure = frame.scene.scene.camera.exposure_scale
    # a stage's DomeLight adds to the pipeline's ambient: both are a uniform sky
    dome = frame.scene.scene.dome
    set_uniform(prog, "u_ambient", tuple((float(a) + float(d)) * exposure
                                         for a, d in zip(params.ambient, dome, strict=True)))


def hdr_aov(name: str, frame: Frame, texture: str) -> Aov:
    return Aov(name, read_texture(frame.textures[texture]), ("R", "G", "B", "A"))


def bind_gbuffer(prog: moderngl.Program, frame: Frame) -> None:
    """The G-buffer textures and what common/deferred.glsl needs to rebuild positions."""
    for unit, (uniform, desc) in enumerate(zip(
            ("u_depth", "u_normal_material", "u_albedo_roughness"), TARGETS, strict=True)):
        frame.textures[desc.name].use(unit)
        set_uniform(prog, uniform, unit)
    set_uniform(prog, "u_inverse_view_projection",
                gl_matrix(np.linalg.inv(frame.camera.view_projection)))
    set_uniform(prog, "u_size", (float(frame.width), float(frame.height)))
    bind_extended(prog, frame, EXTENDED_UNIT)


class LightingPass(RenderPass):
    type_name = "lighting"
    Params = LightingParams

    def inputs(self) -> list[str]:
        return [d.name for d in TARGETS] + ([self.params.occlusion] if self.params.occlusion else [])

    def outputs(self) -> list[ResourceDesc]:
        return [ResourceDesc("lighting", 4, "f2")]

    def aovs(self) -> dict[str, str]:
        return {"lighting": "R G B A: scene-linear result of the lighting pass, A = coverage"}

    def setup(self, frame: Frame) -> None:
        ctx, mode = frame.ctx, self.params.mode
        self.defines: dict[str, object] = shading_defines(self.params.shading_model)
        if EXTENDED[0].name in frame.textures:
            self.defines["EXTENDED_GBUFFER"] = 1
        self.grid: LightGrid | None = None
        self.volumes: LightVolumes | None = None
        if mode == "fullscreen":
            self.program = program(ctx, "fullscreen.vert", "lighting.frag", self.defines)
        elif mode == "volumes":
            self.volumes = LightVolumes(frame, self.defines)
            self.program = self.lists_program(frame, VOLUMES=1)
        else:
            slices = self.params.slices if mode == "clustered" else 1
            # blinn_phong's specular lacks the n.l factor: a light behind a surface still adds
            self.grid = LightGrid(ctx, frame.size, self.params.tile_size, slices,
                                  facing=self.params.shading_model != "blinn_phong")
            # tiled mode reads the block lists; the tile lists when those would not fit, or
            # when tiles are not made of whole blocks
            self.program = self.lists_program(frame, REFINED=int(self.grid.refine_program is not None))
        self.unrefined: moderngl.Program | None = None
        self.vao = fullscreen_vao(ctx, self.program)
        self.fbo = ctx.framebuffer(color_attachments=[frame.textures["lighting"]])

    def lists_program(self, frame: Frame, **extra: object) -> moderngl.Program:
        """lighting_lists.frag for this mode's grid; ``extra`` defines select variants."""
        grid = self.grid.defines if self.grid else {"TILE_SIZE": 16, "SLICES": 1}
        defines = {**self.defines, **grid, "VOLUMES": 0, "COUNT_ONLY": 0, "FLOOR": 0, "REFINED": 0,
                   **extra}
        return program(frame.ctx, "fullscreen.vert", "lighting_lists.frag", defines)

    def execute(self, frame: Frame) -> None:
        if self.volumes:
            prog = self.volumes.program
            bind_gbuffer(prog, frame)
            apply_shading_uniforms(prog, self.params, frame)
            set_uniform(prog, "u_view_projection", gl_matrix(frame.camera.view_projection))
            self.volumes.draw(frame)
        prog = self.program
        if self.grid:
            self.grid.build(frame, self.params.cutoff)
            frame.stats["light_list_entries"] = self.grid.pairs
            if self.grid.refine_program is not None and not self.grid.refined:
                if self.unrefined is None:
                    self.unrefined = self.lists_program(frame)
                prog = self.unrefined
        self.shade(frame, prog)

    def shade(self, frame: Frame, prog: moderngl.Program,
              target: moderngl.Framebuffer | None = None) -> None:
        """The full-screen shading draw of the current mode (into ``lighting`` by default)."""
        bind_gbuffer(prog, frame)
        apply_shading_uniforms(prog, self.params, frame)
        if self.volumes:
            self.volumes.accumulated.use(3)
            set_uniform(prog, "u_accumulated", 3)
        if self.grid:
            self.grid.set_uniforms(prog, frame)
            self.grid.bind()
        set_uniform(prog, "u_use_occlusion", self.params.occlusion is not None)
        if self.params.occlusion:
            frame.textures[self.params.occlusion].use(len(TARGETS) + 1)
            set_uniform(prog, "u_occlusion", len(TARGETS) + 1)
        (target or self.fbo).use()
        frame.ctx.enable_only(moderngl.NOTHING)
        frame.scene.bind_storage()
        vao = self.vao if prog is self.program else fullscreen_vao(frame.ctx, prog)
        vao.render(vertices=3)
        if vao is not self.vao:
            vao.release()

    def read_aov(self, name: str, frame: Frame) -> Aov:
        return hdr_aov(name, frame, "lighting")

    def release(self) -> None:
        """Free the mode's buffers (the benchmark runs many modes on one context)."""
        for obj in (self.grid, self.volumes, self.vao, self.fbo, self.program, self.unrefined):
            if obj is not None:
                obj.release()
