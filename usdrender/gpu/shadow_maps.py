"""Shadow maps on the GPU (docs/lights.md, Shadows).

One object per shadows pass, kept by the session: the pass calls ``prepare`` each frame, which
plans the maps (usdrender.gpu.shadow_plan), renders them and uploads their records unless the
camera, the scene and the settings are those it last rendered for; the shading passes bind
them.

- All 2D maps (cascades, perspective maps) are layers of one DEPTH_COMPONENT32F texture
  array, all cube faces layers of another (six per light): one indirect multi-draw of the
  scene's opaque casters per layer into the layer as the framebuffer's only attachment (no
  colour target, gpu/depth_layers.py: the shaders turn the window depth back into a distance, see
  ShadowMap.depth_to_distance). A smaller map uses the corner of a larger array's layer.
- The light rows' LIGHT_SHADOWED flag and their ShadowLight index change per frame with the
  budget: the two light buffers are patched in place when they do."""

from __future__ import annotations

import time

import moderngl
import numpy as np

from usdrender.gpu.binder import BUFFER_BINDINGS, Program
from usdrender.gpu.depth_layers import DepthLayers
from usdrender.gpu.shadow_plan import ShadowPlan, plan_shadows
from usdrender.gpu.shadow_settings import ShadowSettings

LIGHT_SHADOWED = 32  # shaders/common/scene.glsl
SHADOW_LIGHT_FLOATS = 16  # shaders/common/shadows.glsl ShadowLight
SHADOW_MAP_FLOATS = 32  # ShadowMap: mat4 and four vec4
# the records' uniform blocks (SHADOW_RECORDS_UNIFORM in shaders/common/shadows.glsl): the
# buffers hold at least that much, as GL asks of a buffer bound to a block
MAX_UNIFORM_SHADOW_LIGHTS, MAX_UNIFORM_SHADOW_MAPS = 256, 512
SHADOW_COLUMNS = ("shadow_enable", "shadow_color", "shadow_distance", "shadow_falloff",
                  "shadow_falloff_gamma")  # LightSet's ShadowAPI values


def pack_records(plan: ShadowPlan, lights, array_size: int, packed_index: np.ndarray,
                 cube_array_size: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(ShadowLight rows, ShadowMap rows) as shaders/common/shadows.glsl declares them;
    ``packed_index``: each light's row in the Lights buffer (pack_lights' order); the array
    sizes: the 2D and the cube arrays' layer sizes (a smaller map uses a layer's corner)."""
    light_rows = np.zeros((max(len(plan.lights), 1), SHADOW_LIGHT_FLOATS), dtype=np.float32)
    map_rows = np.zeros((max(plan.maps, 1), SHADOW_MAP_FLOATS), dtype=np.float32)
    first, layer_2d, layer_cube = 0, 0, 0
    for k, shadowed in enumerate(plan.lights):
        i = shadowed.index
        light_rows[k, 0:4] = (first, len(shadowed.maps), shadowed.kind, shadowed.filter)
        light_rows[k, 4:6] = shadowed.size
        light_rows[k, 8:11] = lights.shadow_color[i]
        light_rows[k, 12:16] = (lights.shadow_distance[i], lights.shadow_falloff[i],
                                lights.shadow_falloff_gamma[i], packed_index[i])
        for m in shadowed.maps:
            row = map_rows[first]
            row[0:16] = m.view_projection.T.reshape(16)  # GLSL mat4 is column-major
            if m.cube:
                layer, layer_cube = layer_cube, layer_cube + 1
                scale = m.size / (cube_array_size or m.size)
            else:
                layer, layer_2d = layer_2d, layer_2d + 1
                scale = m.size / array_size
            row[16:19], row[19] = m.right, layer
            row[20:23], row[23] = m.up, scale
            row[24:28] = (m.size, m.texel, float(m.ortho), m.depth_range)
            row[28:30] = m.depth_to_distance
            row[30] = 0.5 * m.texel * m.size  # perspective: tan of the half angle
            first += 1
    return light_rows, map_rows


class ShadowMaps:
    def __init__(self, ctx: moderngl.Context, programs=None):
        """``programs``: unused (a Resource's maker receives the session's cache)."""
        self.ctx = ctx
        self.plan = ShadowPlan()
        self.key = None
        self.stats: dict = {"shadowed": 0, "unshadowed_over_budget": 0, "maps": 0}
        self.ms = 0.0  # time of the last rendering of the maps
        self.layers = DepthLayers(ctx)
        self.lights_buf = ctx.buffer(reserve=SHADOW_LIGHT_FLOATS * 4 * MAX_UNIFORM_SHADOW_LIGHTS)
        self.maps_buf = ctx.buffer(reserve=SHADOW_MAP_FLOATS * 4 * MAX_UNIFORM_SHADOW_MAPS)
        self.maps_2d = self.layers.array("2d", 1, 1)
        self.maps_cube = self.layers.array("cube", 1, 1)

    # -- per frame ----------------------------------------------------------------------------
    def prepare(self, context, settings: ShadowSettings, cutoff: float, transparent_opaque: bool) -> bool:
        """Plan and render this frame's maps unless they were made for the same camera, scene
        and settings; True when they were rendered."""
        gpu = context.scene
        camera = context.camera
        lights = gpu.scene.lights
        # the ShadowAPI values may be animated where no GPU buffer changes (which lights cast)
        casting = b"".join(getattr(lights, name).tobytes() for name in SHADOW_COLUMNS)
        key = (camera.view.tobytes(), camera.projection.tobytes(), settings, cutoff, id(gpu),
               gpu.generation, context.size, transparent_opaque, casting)
        if key == self.key:
            return False
        start = time.perf_counter()
        scene = gpu.scene
        plan = plan_shadows(scene.lights, camera, scene.bounds, settings,
                            context.width / max(context.height, 1), cutoff, height=context.height)
        self._render(context, plan, transparent_opaque)
        self.plan, self.key = plan, key
        gpu.set_shadow_records(self._records(scene.lights, plan))
        self.ctx.finish()
        self.ms = (time.perf_counter() - start) * 1000.0
        self.stats = {"shadowed": len(plan.lights), "unshadowed_over_budget": plan.over_budget,
                      "offscreen": plan.offscreen, "maps": plan.maps,
                      "caster_instances": self.layers.draws[0],
                      "caster_instances_unculled": self.layers.draws[1],
                      "texels": sum(m.size * m.size for s in plan.lights for m in s.maps),
                      "lights": [scene.lights.paths[s.index] for s in plan.lights],
                      "ms": round(self.ms, 3)}
        return True

    def invalidate(self) -> None:
        """Make the next ``prepare`` render the maps even for the same frame (benchmarks)."""
        self.key = None

    def _records(self, lights, plan: ShadowPlan) -> np.ndarray:
        """Each light's ShadowLight index (-1: unshadowed), in the scene's light order."""
        index = np.full(len(lights), -1, dtype=np.int64)
        for k, shadowed in enumerate(plan.lights):
            index[shadowed.index] = k
        return index

    def _render(self, context, plan: ShadowPlan, transparent_opaque: bool) -> None:
        flat = [m for light in plan.lights for m in light.maps if not m.cube]
        cubes = [m for light in plan.lights for m in light.maps if m.cube]
        size_2d = max((m.size for m in flat), default=1)
        size_cube = max((m.size for m in cubes), default=1)
        self.maps_2d = self.layers.array("2d", size_2d, max(len(flat), 1))
        self.maps_cube = self.layers.array("cube", size_cube, max(len(cubes), 1))
        light_rows, map_rows = pack_records(plan, context.scene.scene.lights, size_2d,
                                            context.scene.packed_light_index, size_cube)
        for buf, rows, held in ((self.lights_buf, light_rows, MAX_UNIFORM_SHADOW_LIGHTS),
                                (self.maps_buf, map_rows, MAX_UNIFORM_SHADOW_MAPS)):
            data = rows.tobytes()
            size = max(len(data), held * rows.shape[1] * 4)
            if buf.size != size:
                buf.orphan(size)
            buf.write(data)
        # each map's layer, in the order pack_records numbered them
        layers = {"2d": 0, "cube": 0}
        views = []
        for shadowed in plan.lights:
            for m in shadowed.maps:
                which = "cube" if m.cube else "2d"
                views.append((m, self.maps_cube if m.cube else self.maps_2d, layers[which]))
                layers[which] += 1
        self.layers.render(context, views, transparent_opaque)

    @property
    def records_fit_uniform(self) -> bool:
        """Whether this frame's records fit the uniform blocks of SHADOW_RECORDS_UNIFORM."""
        plan = self.plan
        return len(plan.lights) <= MAX_UNIFORM_SHADOW_LIGHTS and plan.maps <= MAX_UNIFORM_SHADOW_MAPS

    def bind(self, program: Program, uniform: bool = False) -> None:
        """The maps and their records, for a program including common/shadows.glsl;
        ``uniform``: one compiled with SHADOW_RECORDS_UNIFORM (records_fit_uniform)."""
        program.texture("u_shadow_maps", self.maps_2d)
        program.texture("u_shadow_cubes", self.maps_cube)
        for buf, block in ((self.lights_buf, "ShadowLights"), (self.maps_buf, "ShadowMaps")):
            if uniform:
                buf.bind_to_uniform_block(BUFFER_BINDINGS[block])
            else:
                buf.bind_to_storage_buffer(BUFFER_BINDINGS[block])

    def gl_objects(self) -> list:
        """What it holds across frames (released with the GPU scene)."""
        return [*self.layers.gl_objects(), self.lights_buf, self.maps_buf]

    def release(self) -> None:
        self.layers.release()
        self.lights_buf.release()
        self.maps_buf.release()
