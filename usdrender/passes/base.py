"""The render-pass contract: declared parameters, inputs, outputs and AOVs, in the spirit of
Falcor's RenderPass::reflect() and Frostbite's FrameGraph. Passes never reach into each other;
they meet only through named resources held by the graph."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import moderngl
import numpy as np
from pydantic import BaseModel, ConfigDict

from usdrender.gpu.scene_buffers import CameraData, GpuScene

REGISTRY: dict[str, type[RenderPass]] = {}


class PassParams(BaseModel):
    """Base for a pass's YAML parameters: unknown keys are errors."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)


@dataclass(frozen=True)
class ResourceDesc:
    """A texture a pass writes: allocated by the graph before any pass runs."""

    name: str
    components: int
    dtype: str  # moderngl dtype: f1, f2, f4, nu2, ...
    depth: bool = False
    scale: int = 1  # 2: half the frame's resolution (rounded up)

    def size(self, width: int, height: int) -> tuple[int, int]:
        return -(-width // self.scale), -(-height // self.scale)

    @property
    def bytes_per_pixel(self) -> int:
        """Per texel of this resource (a pixel of the frame when scale is 1)."""
        size = {"f1": 1, "nu1": 1, "u1": 1, "f2": 2, "nu2": 2, "u2": 2, "f4": 4, "u4": 4, "i4": 4}
        return 4 if self.depth else size[self.dtype] * self.components


@dataclass
class Aov:
    """An image ready for a writer: float32 H x W x C pixels (top row first) and channel names."""

    name: str
    pixels: np.ndarray
    channels: tuple[str, ...]
    precision: str = "half"  # "half" or "float" in EXR


@dataclass
class Frame:
    """What a pass sees while the graph runs."""

    ctx: moderngl.Context
    scene: GpuScene
    camera: CameraData
    width: int
    height: int
    textures: dict[str, moderngl.Texture]
    colour: object = None  # usdrender.output.colour.ColourManager
    stats: dict = field(default_factory=dict)  # pass-specific figures for render.json

    @property
    def size(self) -> tuple[int, int]:
        return self.width, self.height


class RenderPass:
    """One pass: subclasses set ``type_name`` and ``Params`` and register themselves."""

    type_name: ClassVar[str] = ""
    Params: ClassVar[type[PassParams]] = PassParams

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if cls.type_name:
            REGISTRY[cls.type_name] = cls

    def __init__(self, params: PassParams):
        self.params = params

    # -- declaration, before any GL work --------------------------------------------------
    def inputs(self) -> list[str]:
        return []

    def outputs(self) -> list[ResourceDesc]:
        return []

    def aovs(self) -> dict[str, str]:
        """AOV name -> one-line description of what this pass can write."""
        return {}

    # -- execution ---------------------------------------------------------------------------
    def setup(self, frame: Frame) -> None:
        """Compile programs and make framebuffers; called once per render."""

    def execute(self, frame: Frame) -> None:
        raise NotImplementedError

    def read_aov(self, name: str, frame: Frame) -> Aov:
        raise KeyError(name)


_READ_TYPES = {"f1": np.uint8, "nu1": np.uint8, "f2": np.float16, "nu2": np.uint16,
               "u2": np.uint16, "f4": np.float32}


def read_texture(tex: moderngl.Texture, components: int | None = None) -> np.ndarray:
    """Texture contents, top row first (GL's origin is bottom-left): float32 H x W x C for
    float and normalized formats, the raw integers for integer formats."""
    if tex.depth:
        data = np.frombuffer(tex.read(), dtype=np.float32).reshape(tex.height, tex.width, 1)
    else:
        arr = np.frombuffer(tex.read(), dtype=_READ_TYPES[tex.dtype])
        data = arr.reshape(tex.height, tex.width, tex.components)
        if tex.dtype in ("f1", "nu1"):
            data = data.astype(np.float32) / 255.0
        elif tex.dtype == "nu2":
            data = data.astype(np.float32) / 65535.0
        elif tex.dtype != "u2":
            data = data.astype(np.float32)
    data = data[::-1]
    if components is not None:
        data = data[:, :, :components]
    return np.ascontiguousarray(data)


def shading_defines(model: str) -> dict[str, object]:
    """Shader defines selecting a shading model (see shaders/common/lights.glsl)."""
    return {"BLINN_PHONG": int(model == "blinn_phong")}


def set_uniform(program: moderngl.Program, name: str, value) -> None:
    """Set a uniform if the compiler kept it (unused ones are optimized away)."""
    if name in program:
        member = program[name]
        if isinstance(value, bytes):
            member.write(value)
        else:
            member.value = value


def fullscreen_vao(ctx: moderngl.Context, program: moderngl.Program) -> moderngl.VertexArray:
    return ctx.vertex_array(program, [])


def draw_scene(frame: Frame, vao: moderngl.VertexArray, commands: list[int] | None = None) -> None:
    """Draw the scene (or only ``commands``, in that order) with a program built on
    geometry.vert: camera uniforms, the camera's clipping planes enabled only for these draws."""
    from usdrender.gpu.depth import enable_clip_planes
    from usdrender.gpu.scene_buffers import gl_matrix

    program = vao.program
    cam = frame.camera
    program["u_view_projection"].write(gl_matrix(cam.view_projection))
    planes = np.zeros((8, 4), dtype=np.float32)
    planes[: len(cam.clip_planes)] = cam.clip_planes
    set_uniform(program, "u_clip_planes", [tuple(p) for p in planes])
    enable_clip_planes(len(cam.clip_planes))
    try:
        if commands is None:
            frame.scene.draw(vao)
        else:
            frame.scene.draw_commands(vao, commands)
    finally:
        enable_clip_planes(0)
