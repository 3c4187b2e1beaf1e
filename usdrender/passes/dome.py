"""The stage's DomeLights as image-based lighting: a pass that keeps their maps (environment,
GGX-prefiltered chain, irradiance SH, BRDF table) and rebuilds them only when the domes'
textures or colours change. The shading passes read them through their ``dome`` port; a
pipeline need not list it (one is added before the first pass that reads it)."""

from __future__ import annotations

from usdrender.passes.base import Output, PassParams, Reflection, RenderPass, Resource


def _dome_maps(ctx, programs):
    from usdrender.gpu.dome_maps import DomeLighting  # GL, loaded when a graph is built

    return DomeLighting(ctx, programs)


DOME_MAPS = Resource("dome_maps", _dome_maps)


class DomeMapsPass(RenderPass):
    """Prefilters the stage's DomeLights for image-based lighting (rebuilt only when their
    textures or colours change): the environment, a GGX chain, irradiance SH and the BRDF
    table."""

    type_name = "dome"

    class Params(PassParams):
        pass

    def reflect(self, features=None) -> Reflection:
        return Reflection(outputs=[Output("maps", DOME_MAPS, description=(
            "the domes' prefiltered maps and uniforms"))])

    def execute(self, context) -> None:
        dome = context.output("maps")
        context.changed = dome.update(context.scene.scene)
        context.stats["dome"] = dome.stats
