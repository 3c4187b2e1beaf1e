"""Shadow maps as a pass of their own: plans this frame's maps for the stage's casting lights
(which lights cast comes from UsdLux ShadowAPI), renders them depth-only and publishes them as
a Resource the shading passes read through their ``shadows`` port. A pipeline need not list
it: one is added before the first pass that shades with shadows, with that pass's ``shadows``
parameters; a ``shadows`` entry of its own in the pipeline takes its place."""

from __future__ import annotations

from pydantic import Field

from usdrender.gpu.shadow_settings import ShadowSettings
from usdrender.passes.base import (
    Output,
    PassParams,
    Reflection,
    RenderPass,
    Resource,
    SceneFeatures,
)
from usdrender.scene.types import DEFAULT_CUTOFF


def _shadow_maps(ctx, programs):
    from usdrender.gpu.shadow_maps import ShadowMaps  # GL, loaded when a graph is built

    return ShadowMaps(ctx)


SHADOW_MAPS = Resource("shadow_maps", _shadow_maps)


class ShadowMapParams(ShadowSettings, PassParams):
    cutoff: float = Field(DEFAULT_CUTOFF, gt=0.0, le=1e6, description=(
        "irradiance where a light's range ends, as the shading passes' cutoff: lights are "
        "ranked and their maps fitted to that range"))


def casts_shadows(settings: ShadowSettings, features: SceneFeatures | None) -> bool:
    """Whether maps can exist: settings that allow some and a scene with a casting light
    (None while validating: they might)."""
    return settings.casts and (features is None or features.casting_lights)


class ShadowMapsPass(RenderPass):
    """Renders the shadow maps of the stage's casting lights for this frame (cascades for
    distant lights, perspective maps for spots, rects and disks, cubes for spheres and
    cylinders), within a budget of lights; re-rendered only when the camera, the scene or its
    lights' ShadowAPI values change."""

    type_name = "shadows"
    Params = ShadowMapParams

    def reflect(self, features=None) -> Reflection:
        # nothing to offer when no light can cast: the shading passes compile lookups out
        if not casts_shadows(self.params, features):
            return Reflection()
        return Reflection(outputs=[Output("maps", SHADOW_MAPS, description=(
            "the lights' shadow maps and their records"))])

    def execute(self, context) -> None:
        maps = context.output("maps")
        settings = ShadowSettings(**self.params.model_dump(exclude={"cutoff"}))
        context.changed = maps.prepare(context, settings, self.params.cutoff,
                                       context.features.transparent_opaque)
        context.stats["shadows"] = maps.stats
