"""A strict binder around a linked moderngl program.

- Every sampler and image uniform the linker kept gets its own texture or image unit when the
  program is linked; passes bind textures by uniform name and never choose units.
- Storage buffers are bound by block name, at the point BUFFER_BINDINGS gives it (the same
  table is injected into every shader as BINDING_* defines).
- Setting a uniform the source never declares is a mistake (a misspelt name): an error when
  strict (the tests), else a warning once. A declared uniform the compiler optimized away is
  skipped silently, as it should be.
"""

from __future__ import annotations

import re
import weakref

import moderngl

from usdrender import log

BUFFER_BINDINGS = {
    "Objects": 0, "Materials": 1, "Lights": 2,
    "TileDepths": 3, "CellRanges": 4, "CellLights": 5,
    "BlockTotal": 6, "BlockRanges": 7, "BlockLights": 8,
    "LightDetails": 9,
    "NonFinite": 10,  # the HDR clamp's NaN counter (shaders/common/hdr_output.glsl)
    "ShadowLights": 11, "ShadowMaps": 12,  # shaders/common/shadows.glsl
    "ObjectIds": 13, "TriangleFaces": 14,  # shaders/ids.frag
    "LightGroups": 15,  # shaders/common/aov_splits.glsl
    "DomeDirections": 16,  # a uniform block: shaders/common/dome_visibility.glsl
    "MotionObjects": 17,  # shaders/motion.vert
    "Vpls": 18,  # a uniform block: shaders/common/indirect.glsl
    "SortCells": 19,  # shaders/light_sort.comp
    "DomeRefine": 20,  # shaders/dome_occlusion.frag and dome_occlusion_refine.comp
}

# GL enums of sampler and image uniform types (glGetActiveUniform)
SAMPLER_TYPES = frozenset({
    0x8B5D, 0x8B5E, 0x8B5F, 0x8B60, 0x8B61, 0x8B62, 0x8B63, 0x8B64,  # 1D 2D 3D cube shadows rect
    0x8DC0, 0x8DC1, 0x8DC3, 0x8DC4, 0x8DC5,  # arrays, buffer, shadows
    0x8DC9, 0x8DCA, 0x8DCB, 0x8DCC, 0x8DCE, 0x8DCF,  # int samplers
    0x8DD1, 0x8DD2, 0x8DD3, 0x8DD4, 0x8DD6, 0x8DD7,  # unsigned int samplers
    0x900C, 0x900D, 0x900E, 0x900F,  # cube map arrays
    0x9108, 0x9109, 0x910A, 0x910B, 0x910C, 0x910D,  # multisample
})
IMAGE_TYPES = frozenset(range(0x904C, 0x906D))

_DECLARATION = re.compile(r"\buniform\s+(?:(?:lowp|mediump|highp)\s+)?\w+\s+([^;{()]+);")


def declared_uniforms(source: str) -> frozenset[str]:
    """Names declared `uniform TYPE name[, name...];` in a GLSL source (blocks excluded)."""
    names = set()
    for declarators in _DECLARATION.findall(source):
        for part in declarators.split(","):
            name = part.split("[")[0].split("=")[0].strip()
            if name:
                names.add(name)
    return frozenset(names)


# Sampler objects stay bound to their unit until cleared and override the parameters of any
# texture bound there later; per context, the units that hold one.
_SAMPLED_UNITS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


class BindError(RuntimeError):
    """A uniform, texture or buffer name the shader does not declare (strict mode)."""


class Program:
    """A linked program (or compute shader) with its units assigned."""

    def __init__(self, mgl: moderngl.Program | moderngl.ComputeShader, source: str, label: str,
                 strict: bool = False, files: tuple[str, ...] = ()):
        self.mgl, self.label, self.strict = mgl, label, strict
        self.files = frozenset(files)  # the shader files it was built from (relative to shaders/)
        self.link_ms = 0.0  # what compiling and linking it took (set by the program cache)
        self.declared = declared_uniforms(source)
        self.units: dict[str, int] = {}
        self.image_units: dict[str, int] = {}
        self._warned: set[str] = set()
        unit = image = 0
        for name in mgl:
            member = mgl[name]
            if not isinstance(member, moderngl.Uniform):
                continue
            count = max(member.array_length, 1)
            if member.gl_type in SAMPLER_TYPES:
                self.units[name] = unit
                member.value = unit if count == 1 else list(range(unit, unit + count))
                unit += count
            elif member.gl_type in IMAGE_TYPES:
                self.image_units[name] = image
                member.value = image if count == 1 else list(range(image, image + count))
                image += count

    # -- names ---------------------------------------------------------------------------------
    def _known(self, name: str) -> bool:
        """True when the linker kept ``name``; False when it is declared but unused; raises or
        warns once when the source never declares it."""
        if name in self.mgl:
            return True
        if name not in self.declared:
            message = f"{self.label}: no uniform {name!r} in the shader"
            if self.strict:
                raise BindError(message)
            if name not in self._warned:
                self._warned.add(name)
                log.warn(message)
        return False

    def includes(self, name: str) -> bool:
        """Whether ``name`` (e.g. common/ambient.glsl) is part of the program's sources."""
        return name in self.files

    def __contains__(self, name: str) -> bool:
        return name in self.mgl

    def __getitem__(self, name: str):
        return self.mgl[name]

    # -- values --------------------------------------------------------------------------------
    def set(self, name: str, value) -> None:
        if not self._known(name):
            return
        member = self.mgl[name]
        if isinstance(value, bytes):
            member.write(value)
        elif isinstance(value, list) and 1 < member.array_length < len(value):
            member.value = value[: member.array_length]  # the compiler kept the leading ones
        else:
            member.value = value

    def uniforms(self, **values) -> None:
        for name, value in values.items():
            self.set(name, value)

    def unit(self, name: str, index: int = 0) -> int | None:
        """The texture unit of sampler ``name`` (element ``index`` of an array)."""
        if not self._known(name) or name not in self.units:
            return None
        if index >= max(self.mgl[name].array_length, 1):
            return None
        return self.units[name] + index

    def texture(self, name: str, texture, index: int = 0, sampler=None) -> None:
        """Bind ``texture`` (and ``sampler``) to the unit of sampler uniform ``name``."""
        unit = self.unit(name, index)
        if unit is None:
            return
        texture.use(unit)
        sampled = _SAMPLED_UNITS.setdefault(self.mgl.ctx, {})
        if sampler is not None:
            sampler.use(unit)
            sampled[unit] = sampler
        elif unit in sampled:
            stale = sampled.pop(unit)
            # one released with an earlier graph of the session is unbound already: GL unbinds
            # a deleted sampler from every unit
            if type(stale.mglo).__name__ != "InvalidObject":
                stale.clear(unit)

    def textures(self, **bindings) -> None:
        for name, texture in bindings.items():
            if texture is not None:
                self.texture(name, texture)

    def image(self, name: str, texture, read: bool = True, write: bool = True) -> None:
        if self._known(name) and name in self.image_units:
            texture.bind_to_image(self.image_units[name], read=read, write=write)

    def buffer(self, block: str, buffer) -> None:
        """Bind a storage buffer at its block's point in BUFFER_BINDINGS."""
        if block not in BUFFER_BINDINGS:
            raise BindError(f"{self.label}: storage block {block!r} has no binding in "
                            "usdrender.gpu.binder.BUFFER_BINDINGS")
        buffer.bind_to_storage_buffer(BUFFER_BINDINGS[block])

    # -- compute -------------------------------------------------------------------------------
    def run(self, x: int = 1, y: int = 1, z: int = 1) -> None:
        self.mgl.run(x, y, z)

    def release(self) -> None:
        self.mgl.release()
