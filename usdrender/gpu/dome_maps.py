"""The stage's DomeLights on the GPU, as image-based lighting (shaders/common/ibl.glsl).

One object per GPU scene holds everything the shading programs read, and ``bind`` is the one
call each of them makes:

- the environment: every emitting dome summed into one lat-long (each scaled by its radiance
  and ``inputs:specular``; an untextured dome adds its colour), stored in the frame of the
  first textured dome so that one dome is never resampled; mipmapped, it is the background;
- the GGX chain: the environment prefiltered on the GPU (dome_prefilter.comp), level k at
  roughness k / (levels - 1), the coarsest level 16 texels wide;
- the BRDF table of brdf.glsl's lobe (gpu/brdf_lut.py, shipped in usdrender/data);
- the irradiance map: the domes' radiance (each scaled by its radiance and ``inputs:diffuse``)
  convolved with the clamped cosine exactly (scene/envmap.py's irradiance_latlong, 128 x 65,
  in the environment's frame; milliseconds per build), read by the shading's diffuse;
- 9 SH coefficients of the same irradiance in world space, from each texture's coefficients
  rotated by its dome's transform, for the indirect maps' surfels (band-limited: under a hard
  horizon they ring by a few per cent, which the shading's map does not).

The maps are rebuilt only when the domes' textures, formats, relative orientations or relative
colours (specular and diffuse) change: a render's frames reuse them, and a single dome that
turns or brightens over the frames only changes uniforms (its rotation, its scales and the
rotated SH)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import moderngl
import numpy as np

from usdrender.gpu.binder import Program
from usdrender.gpu.brdf_lut import brdf_texture
from usdrender.gpu.shaders import ProgramCache
from usdrender.scene.dome_directions import REC709_LUMA, reduced_radiance
from usdrender.scene.envmap import (
    IRRADIANCE_WIDTH,
    SH_COSINE,
    SH_Y0,
    halve_latlong,
    irradiance_latlong,
    radiance_rgb,
    reduce_latlong,
    rotate_latlong,
    sh9_project,
    sh9_rotation,
    to_latlong,
)
from usdrender.scene.types import Dome, Scene

PREFILTER_SAMPLES = 128
MIN_LEVEL_WIDTH = 16  # the roughest level still resolves a lobe of roughness 1
PREFILTER_WIDTHS = (512, 1024)  # the chain's first level: at least 6 roughness levels
UNIFORM_WIDTH = 32  # the environment of untextured domes only (constant)
MAX_ENVIRONMENT_WIDTH = 8192
SH_CONSTANT = SH_Y0 * 4.0 * math.pi  # band-0 coefficient of a unit constant


@dataclass
class _Source:
    """A dome texture converted once per run: lat-long radiance and its SH coefficients."""

    latlong: np.ndarray  # (H, W, 3) float32
    sh: np.ndarray  # (9, 3) in the dome's own frame
    reduced: np.ndarray  # the lat-long at the irradiance's width, area-weighted


def _source(dome: Dome) -> _Source:
    latlong = to_latlong(radiance_rgb(dome.image.pixels, dome.image.eight_bit), dome.format)
    while latlong.shape[1] > MAX_ENVIRONMENT_WIDTH:
        latlong = halve_latlong(latlong)
    latlong = np.ascontiguousarray(latlong, dtype=np.float32)
    return _Source(latlong, sh9_project(latlong), reduce_latlong(latlong, IRRADIANCE_WIDTH))


def _key_array(a: np.ndarray) -> tuple:
    return tuple(np.round(np.asarray(a, dtype=np.float64), 9).ravel().tolist())


class DomeLighting:
    def __init__(self, ctx: moderngl.Context, programs: ProgramCache | None = None):
        """``programs``: the session's program cache (the prefilter is compiled there and
        shared); without one the domes keep a cache of their own."""
        self.ctx = ctx
        self._own_programs = programs is None
        self.programs = ProgramCache(ctx) if programs is None else programs
        self._sources: dict[tuple[str, str], _Source] = {}
        self._key: tuple | None = None
        self.lut = self._constant_map(np.zeros(3))  # the BRDF table once a dome needs it
        self._lut_ready = False
        self.environment = self._constant_map(np.zeros(3))
        self.prefiltered = self._constant_map(np.zeros(3))
        self.irradiance = self._constant_map(np.zeros(3))
        self.enabled = True  # bench frame turns the domes off to time them
        self.active = False  # the scene has an emitting dome
        self.sh = np.zeros((9, 3))
        self.world_to_env = np.eye(3)
        self.specular_scale = 0.0
        self.diffuse_scale = 0.0
        self.max_lod = 0.0
        self.stats: dict = {"domes": 0}
        # the environment's RGB and luminance, small, for the occlusion's directions (None:
        # constant)
        self.radiance: np.ndarray | None = None
        self.luminance: np.ndarray | None = None
        self.mean_radiance = np.zeros(3)  # the environment's mean RGB (a constant dome's colour)
        self.builds = 0  # counts the rebuilds of the maps (the visibility directions' key)

    # -- per frame ---------------------------------------------------------------------------
    def update(self, scene: Scene) -> bool:
        """Follow the scene's domes; True when the maps were rebuilt (not once per frame)."""
        domes = [d for d in scene.domes if d.emits]
        self.active = bool(domes)
        if not domes:
            self.stats = {"domes": 0}
            return False
        textured = [d for d in domes if d.image is not None]
        frame = textured[0].rotation if textured else np.eye(3)
        specular = [np.asarray(d.radiance) * d.specular for d in domes]
        diffuse = [np.asarray(d.radiance) * d.diffuse for d in domes]
        scale = max(float(s.max()) for s in specular) or 1.0
        diffuse_scale = max(float(s.max()) for s in diffuse) or 1.0
        parts = tuple((d.texture, d.format, _key_array(frame.T @ d.rotation) if d.image is not None
                       else (), _key_array(s / scale), _key_array(e / diffuse_scale))
                      for d, s, e in zip(domes, specular, diffuse, strict=True))
        rebuilt = parts != self._key
        if rebuilt:
            self._build(domes, frame, [s / scale for s in specular], [e / diffuse_scale for e in diffuse])
            self._key = parts
        exposure = scene.camera.exposure_scale
        self.world_to_env = frame.T
        self.specular_scale = scale * exposure
        self.diffuse_scale = diffuse_scale * exposure
        self.sh = self._irradiance_sh(domes) * SH_COSINE[:, None] * exposure
        self.stats["domes"] = len(domes)
        return rebuilt

    def _irradiance_sh(self, domes: list[Dome]) -> np.ndarray:
        sh = np.zeros((9, 3))
        for dome in domes:
            weight = np.asarray(dome.radiance) * dome.diffuse
            if dome.image is None:
                sh[0] += SH_CONSTANT * weight
            else:
                local = self._source_for(dome).sh
                sh += (sh9_rotation(dome.rotation) @ local) * weight
        return sh

    def _source_for(self, dome: Dome) -> _Source:
        key = (dome.texture, dome.format)
        if key not in self._sources:
            self._sources[key] = _source(dome)
        return self._sources[key]

    # -- the maps ----------------------------------------------------------------------------
    def _build(self, domes: list[Dome], frame: np.ndarray, colours: list[np.ndarray],
               diffuse_colours: list[np.ndarray]) -> None:
        if not self._lut_ready:
            self.lut.release()
            self.lut = brdf_texture(self.ctx)
            self._lut_ready = True
        start = time.perf_counter()  # the table is read once per process, this once per texture
        sources = [self._source_for(d) if d.image is not None else None for d in domes]
        widths = [s.latlong.shape[1] for s in sources if s is not None]
        width = max(widths) if widths else UNIFORM_WIDTH
        height = max(1, width // 2)
        env = np.zeros((height, width, 3), dtype=np.float32)
        for dome, source, colour in zip(domes, sources, colours, strict=True):
            if source is None:
                env += colour.astype(np.float32)
                continue
            relative = frame.T @ dome.rotation  # env-from-dome
            image = source.latlong
            if not (np.allclose(relative, np.eye(3), atol=1e-9) and image.shape[:2] == (height, width)):
                image = rotate_latlong(image, relative, width, height)
            env += image * colour.astype(np.float32)
        self.radiance = reduced_radiance(env) if widths else None
        self.mean_radiance = env.reshape(-1, 3).mean(axis=0).astype(np.float64)
        self.luminance = None if self.radiance is None else self.radiance @ REC709_LUMA
        self.builds += 1
        self.environment.release()
        # RGBA as the prefiltered chain: llvmpipe compiles its mipmap generation once per format
        # and process (0.3-0.5 s each on this machine, never from the shader cache)
        rgba = np.concatenate([env, np.ones((height, width, 1), np.float32)], axis=-1)
        self.environment = self.ctx.texture((width, height), 4, rgba.tobytes(), dtype="f4")
        self.environment.build_mipmaps()
        self._latlong_sampler(self.environment)
        first = UNIFORM_WIDTH if not widths else int(np.clip(
            2 ** math.ceil(math.log2(width)), *PREFILTER_WIDTHS))
        self.prefiltered.release()
        self.prefiltered = self._prefilter(first)
        irradiance_start = time.perf_counter()
        self.irradiance.release()
        self.irradiance = self._irradiance_map(domes, frame, sources, diffuse_colours)
        irradiance_ms = (time.perf_counter() - irradiance_start) * 1000.0
        self.stats = {
            "domes": len(domes),
            "textures": [{"dome": d.path, "file": d.texture, "format": d.format,
                          "resolution": list(d.resolution)} for d in domes if d.image is not None],
            "environment": [width, height],
            "prefiltered": [first, first // 2],
            "levels": int(self.max_lod) + 1,
            "bake_ms": (time.perf_counter() - start) * 1000.0,
            "irradiance_ms": irradiance_ms,
        }

    def _irradiance_map(self, domes: list[Dome], frame: np.ndarray, sources: list[_Source | None],
                        colours: list[np.ndarray]) -> moderngl.Texture:
        """The domes' diffuse radiance at IRRADIANCE_WIDTH in the environment's frame,
        convolved with the clamped cosine (irradiance_latlong's layout: poles included)."""
        width, height = IRRADIANCE_WIDTH, IRRADIANCE_WIDTH // 2
        radiance = np.zeros((height, width, 3))
        for dome, source, colour in zip(domes, sources, colours, strict=True):
            if source is None:
                radiance += colour
                continue
            relative = frame.T @ dome.rotation
            image = source.reduced
            if not np.allclose(relative, np.eye(3), atol=1e-9):
                image = rotate_latlong(image, relative, width, height)
            radiance += image * colour
        irradiance = irradiance_latlong(radiance, width).astype(np.float32)
        rgba = np.concatenate([irradiance, np.ones(irradiance.shape[:2] + (1,), np.float32)], axis=-1)
        tex = self.ctx.texture((width, irradiance.shape[0]), 4, np.ascontiguousarray(rgba).tobytes(),
                               dtype="f4")
        self._latlong_sampler(tex)
        tex.build_mipmaps(0, 0)  # one level: complete under the maps' mipmapped filter
        return tex

    def _prefilter(self, width: int) -> moderngl.Texture:
        """The GGX chain: level k, (width >> k) wide, at roughness k / (levels - 1)."""
        levels = int(math.log2(max(width // MIN_LEVEL_WIDTH, 1))) + 1
        chain = self.ctx.texture((width, width // 2), 4, dtype="f4")
        chain.build_mipmaps(0, levels - 1)
        prog = self.programs.compute("dome_prefilter.comp")
        prog.texture("u_environment", self.environment)
        prog.uniforms(u_environment_size=tuple(float(s) for s in self.environment.size),
                      u_samples=PREFILTER_SAMPLES)
        for k in range(levels):
            size = (max(1, width >> k), max(1, (width // 2) >> k))
            # one mip level as the image: Program.image binds level 0 only
            chain.bind_to_image(prog.image_units["u_level"], read=False, write=True, level=k)
            prog.uniforms(u_level_size=size, u_roughness=k / (levels - 1) if levels > 1 else 0.0)
            prog.run(-(-size[0] // 8), -(-size[1] // 8))
        self.ctx.memory_barrier()
        self._latlong_sampler(chain)
        self.max_lod = float(levels - 1)
        return chain

    def _constant_map(self, colour: np.ndarray) -> moderngl.Texture:
        # the maps' own format, so that a program bound to either is one variant of llvmpipe's
        tex = self.ctx.texture((1, 1), 4, np.append(np.asarray(colour, np.float32), 1.0).astype(np.float32)
                               .tobytes(), dtype="f4")
        self._latlong_sampler(tex)
        return tex

    @staticmethod
    def _latlong_sampler(tex: moderngl.Texture) -> None:
        tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        tex.repeat_x = True  # longitude wraps around
        tex.repeat_y = False

    # -- the seam every shading program calls -----------------------------------------------
    def bind(self, program: Program) -> None:
        """The textures and uniforms of common/ibl.glsl, by name (the binder picks units; the
        textures carry their own filtering, so no sampler object is bound)."""
        program.set("u_dome_enabled", bool(self.enabled and self.active))
        program.texture("u_dome_environment", self.environment)
        program.texture("u_dome_prefiltered", self.prefiltered)
        program.texture("u_dome_brdf", self.lut)
        program.texture("u_dome_irradiance", self.irradiance)
        program.uniforms(
            # GLSL reads a mat3 column by column: world_to_env.T in C order
            u_dome_world_to_env=np.ascontiguousarray(self.world_to_env.T, dtype=np.float32).tobytes(),
            u_dome_specular_scale=float(self.specular_scale),
            u_dome_diffuse_scale=float(self.diffuse_scale),
            u_dome_max_lod=float(self.max_lod))

    def gl_objects(self) -> list:
        """What it holds across frames."""
        return [self.environment, self.prefiltered, self.irradiance, self.lut]

    def release(self) -> None:
        for tex in (self.environment, self.prefiltered, self.irradiance, self.lut):
            tex.release()
        if self._own_programs:
            self.programs.release()
