"""Indirect diffuse light as a pass of its own: reflective shadow maps of the shadowed lights
(docs/lights.md, "Indirect light") for the first bounce, surfels solved in numpy for the later
ones (usdrender/scene/radiosity.py), published as a Resource of virtual point lights the shading
passes read through their ``indirect_maps`` port. A pipeline need not list it: one is added
before the first shading pass whose ``indirect.enable`` is set, with that pass's ``indirect``
parameters. It offers nothing (and the shading passes compile the gather out) when no light can
cast a shadow."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from usdrender.passes.base import Input, Output, PassParams, Reflection, RenderPass, Resource


def _indirect_maps(ctx, programs):
    from usdrender.gpu.indirect_maps import IndirectMaps  # GL, loaded when a graph is built

    return IndirectMaps(ctx, programs)


INDIRECT_MAPS = Resource("indirect_maps", _indirect_maps)


class IndirectSettings(BaseModel):
    """The indirect light of a shading pass (the same keys under lighting, forward and
    transparent's ``indirect``, and in an ``indirect_maps`` pass)."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)

    enable: bool = Field(False, description=(
        "indirect diffuse light from every light with shadow maps: reflective shadow maps whose "
        "texels are virtual point lights (the first bounce; `bounces` adds the later ones)"))
    size: int = Field(16, ge=2, le=32, description=(
        "texels per side of each light's map (a cube face: half), each one virtual point "
        "light; the gather's cost is linear in their number (at most 1024 in all)"))
    bounces: int = Field(1, ge=1, le=8, description=(
        "bounces of the light in all: 1, the reflective shadow maps alone; more adds the later "
        "bounces from surfels spread over the scene by area, solved in numpy (a path tracer's "
        "bounces: the default pipeline's 4 are Cycles' --bounces 4)"))
    dome: bool = Field(False, description=(
        "the DomeLights' light bounces too: the surfels take what they see of the sky (the "
        "dome occlusion's maps where it is on, else 24 orthographic depth maps over the scene) "
        "and reflect it, as many bounces"))
    surfels: int = Field(256, ge=16, le=512, description=(
        "with bounces above 1, the surfels that carry the later bounces (virtual point lights "
        "of their own: the gather's cost grows by their number)"))
    scale: Literal[1, 2, 4] = Field(4, description=(
        "the lighting pass gathers at 1/scale of the resolution and upsamples by depth "
        "(the forward and transparent passes gather per fragment)"))


class IndirectMapsParams(IndirectSettings, PassParams):
    pass


def offers_indirect(settings: IndirectSettings, features) -> bool:
    """Whether there is indirect light to gather: a light that casts shadows, or with
    ``dome`` a DomeLight (None features: validating, for any scene)."""
    if not settings.enable:
        return False
    return features is None or features.casting_lights or (settings.dome and features.domes)


class IndirectMapsPass(RenderPass):
    """Renders a small reflective shadow map per shadowed light (position, normal, reflected
    flux) and packs its lit texels as virtual point lights for the shading passes; rendered
    again only when the scene, the lights or their shadow views change."""

    type_name = "indirect_maps"
    Params = IndirectMapsParams
    requires = ("shadows", "dome")

    def reflect(self, features=None) -> Reflection:
        if features is not None and not offers_indirect(self.params, features):
            return Reflection()
        return Reflection(
            inputs=[Input("shadows", ("shadows",), optional=True, description=(
                "the shadow maps' plan: which lights, seen how")),
                    Input("dome", ("dome",), optional=True, description=(
                        "the DomeLights' maps (their irradiance, with `dome`)")),
                    Input("dome_visibility", ("dome_visibility",), optional=True, description=(
                        "the dome occlusion's maps, where the pipeline has them: with `dome`, "
                        "the surfels' sky is read from them (else the pass draws its own)")),
                    Input("depth", ("gbuffer.depth",), optional=True, description=(
                        "what the camera sees (a G-buffer's depth), where a distant light's "
                        "nested map puts its finer VPLs"))],
            outputs=[Output("maps", INDIRECT_MAPS, description=(
                "the virtual point lights of the lights' reflective shadow maps"))])

    def setup(self, context) -> None:
        self.seen = (None, None)  # (camera and scene key, box) of the last depth read

    def execute(self, context) -> None:
        maps = context.output("maps")
        dome = context.input("dome") if self.params.dome else None
        context.changed = maps.prepare(context, context.input("shadows"), self.params,
                                       context.features.transparent_opaque, self.seen_box(context),
                                       dome if dome is not None and dome.active else None,
                                       context.input("dome_visibility") if self.params.dome else None)
        context.stats["indirect_maps"] = maps.stats

    def seen_box(self, context):
        """The box of the G-buffer's surfaces (every 4th pixel each way), snapped as
        snapped_box does; read again only when the camera or the scene changed; None
        without a G-buffer (the forward pass) or where it is empty."""
        depth = context.input("depth")
        if depth is None:
            return None
        camera, gpu = context.camera, context.scene
        key = (camera.view.tobytes(), camera.projection.tobytes(), id(gpu), gpu.generation)
        if self.seen[0] != key:
            from usdrender.gpu.conventions import CLEAR_DEPTH
            from usdrender.passes.gbuffer import world_positions

            pixels = context.read(depth)[::4, ::4]
            covered = pixels[..., 0] > CLEAR_DEPTH
            box = None
            if covered.any():
                world = world_positions(pixels, np.linalg.inv(camera.view_projection))[covered]
                box = snapped_box(world.min(axis=0), world.max(axis=0), gpu.scene.bounds)
            self.seen = (key, box)
        return self.seen[1]


def snapped_box(lo: np.ndarray, hi: np.ndarray, bounds) -> tuple[np.ndarray, np.ndarray]:
    """A box grown to multiples of an eighth of its largest side rounded up to a power of
    two, within ``bounds``: a camera moving a little keeps it, and the maps with it."""
    step = 2.0 ** math.ceil(math.log2(max(float((hi - lo).max()), 1e-9))) / 8.0
    a, b = np.floor(lo / step) * step, np.ceil(hi / step) * step
    return np.maximum(bounds[0], a), np.minimum(bounds[1], b)

