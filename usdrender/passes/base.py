"""The render-pass contract, in the spirit of Falcor's RenderPass::reflect() and Frostbite's
FrameGraph: a pass declares its parameters, named input and output ports, the textures it
keeps for itself and the AOVs it can write. The graph (usdrender/graph.py) wires ports,
allocates, checks memory for and releases everything; passes never reach into each other.

This module holds no GL and no USD: pipelines are validated and passes listed without either.
GL reaches a pass only through the PassContext (usdrender/gpu/pass_context.py) given to its
``setup``, ``execute`` and ``read_aov``."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict

if TYPE_CHECKING:
    from usdrender.gpu.pass_context import PassContext

REGISTRY: dict[str, type[RenderPass]] = {}

PREVIOUS = "previous"  # an input's default: the primary output of the nearest earlier pass


class PassParams(BaseModel):
    """Base for a pass's YAML parameters: unknown keys, NaN and infinity are errors."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)


_BYTES = {"f1": 1, "nu1": 1, "u1": 1, "f2": 2, "nu2": 2, "u2": 2, "f4": 4, "u4": 4, "i4": 4}


@dataclass(frozen=True)
class TextureFormat:
    """A texture the graph allocates: components and moderngl dtype, a size of 1/scale of the
    frame's (rounded up, or down for mip-like chains), and its sampling filter."""

    components: int
    dtype: str  # moderngl dtype: f1, f2, f4, nu2, u2, ...
    depth: bool = False
    scale: int = 1
    round_down: bool = False
    linear: bool = False  # LINEAR filtering (else NEAREST)

    def size(self, width: int, height: int) -> tuple[int, int]:
        if self.round_down:
            return width // self.scale, height // self.scale
        return -(-width // self.scale), -(-height // self.scale)

    @property
    def bytes_per_texel(self) -> int:
        return 4 if self.depth else _BYTES[self.dtype] * self.components

    def bytes(self, width: int, height: int) -> int:
        w, h = self.size(width, height)
        return self.bytes_per_texel * w * h

    def describe(self) -> str:
        kind = "depth32f" if self.depth else f"{self.components}x{self.dtype}"
        return kind + (f" at 1/{self.scale}" if self.scale != 1 else "")


@dataclass(frozen=True)
class Input:
    """A named input port. ``default``: resources tried in order when the YAML does not wire
    the port (PREVIOUS, an instance name, or ``instance.port``); an optional port that
    resolves to nothing is left unbound."""

    name: str
    default: tuple[str, ...] = (PREVIOUS,)
    optional: bool = False
    description: str = ""


@dataclass(frozen=True)
class Output:
    """A named output port. The ``primary`` output is the image a following pass reads by
    default; ``alias`` is the resource name pipelines used before ports had names."""

    name: str
    format: TextureFormat
    primary: bool = False
    alias: str | None = None
    description: str = ""


AovKind = Literal["colour", "data", "depth", "display"]


@dataclass(frozen=True)
class AovSpec:
    """An image a pass can write: its channels, kind (colour AOVs are tagged with the working
    colour space; display is the 8-bit PNG), precision and the RenderVar sourceNames that
    ask for it (besides its own name)."""

    name: str
    channels: tuple[str, ...]
    kind: AovKind = "colour"
    precision: Literal["half", "float", "uint8"] = "half"
    sources: tuple[str, ...] = ()
    description: str = ""
    file: str | None = None  # None: NAME.exr
    # SSAA resolve: "box" averages each block (colour, display, AO); "nearest" keeps one sample,
    # since averaging depths, positions or normals across a silhouette invents surfaces
    ssaa_filter: Literal["box", "nearest"] | None = None

    @property
    def filename(self) -> str:
        return self.file or f"{self.name}.exr"

    @property
    def resolve_filter(self) -> str:
        return self.ssaa_filter or ("box" if self.kind in ("colour", "display") else "nearest")

    def renamed(self, name: str) -> AovSpec:
        return AovSpec(name, self.channels, self.kind, self.precision, (), self.description,
                       self.file, self.ssaa_filter)


@dataclass
class Reflection:
    """What one pass instance declares for the graph, given its parameters."""

    inputs: list[Input] = field(default_factory=list)
    outputs: list[Output] = field(default_factory=list)
    internal: dict[str, TextureFormat] = field(default_factory=dict)  # per frame, pass-private
    persistent: dict[str, TextureFormat] = field(default_factory=dict)  # kept across frames
    aovs: list[AovSpec] = field(default_factory=list)

    def output(self, name: str) -> Output | None:
        return next((o for o in self.outputs if o.name == name), None)

    @property
    def primary(self) -> Output | None:
        return next((o for o in self.outputs if o.primary), None)


@dataclass
class AovImage:
    """An image ready for a writer: float32 H x W x C pixels (top row first) and channels."""

    name: str
    pixels: np.ndarray
    channels: tuple[str, ...]
    precision: str = "half"  # "half", "float" or "uint8"


@dataclass(frozen=True)
class SceneFeatures:
    """What a scene asks of the passes beyond their parameters (None while validating a
    pipeline without a scene: passes then declare everything they might need)."""

    extended_gbuffer: bool = False
    casting_lights: bool = False  # a light asks for shadows: shading passes compile lookups in


class RenderPass:
    """One pass type: subclasses set ``type_name`` and ``Params`` and register themselves.
    Instances are cheap and GL-free until the graph calls ``setup``."""

    type_name: ClassVar[str] = ""
    Params: ClassVar[type[PassParams]] = PassParams
    renders_scene: ClassVar[bool] = False  # makes the first image of a chain (lighting, forward)

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if cls.type_name:
            REGISTRY[cls.type_name] = cls

    def __init__(self, params: PassParams, name: str | None = None):
        self.params = params
        self.name = name or self.type_name
        self.wired: dict[str, str | None] = {}  # ports the YAML wires: port -> reference

    @classmethod
    def param_path(cls, params: dict, key: str) -> tuple[str, ...]:
        """Where `--set INSTANCE.KEY=...` writes in the raw parameters (a pass may route keys)."""
        return (key,)

    @classmethod
    def resolve_files(cls, params: PassParams, folder: Path) -> PassParams:
        """Parameters naming files, made absolute against the YAML file's ``folder`` (and
        checked to exist); raises ValueError naming the key."""
        return params

    def precompile(self, programs) -> None:
        """Compile what can be compiled before any stage is opened (user shaders)."""

    @classmethod
    def example(cls) -> RenderPass:
        """An instance with default parameters, for listings and wiring hints."""
        return cls(cls.Params())

    @classmethod
    def summary(cls) -> str:
        return " ".join((cls.__doc__ or "").strip().split("\n\n")[0].split())

    # -- declaration, before any GL work --------------------------------------------------
    def reflect(self, features: SceneFeatures | None = None) -> Reflection:
        return Reflection()

    # -- execution ---------------------------------------------------------------------------
    def setup(self, io: PassContext) -> None:
        """Compile programs and make framebuffers; called once per graph."""

    def execute(self, io: PassContext) -> None:
        raise NotImplementedError

    def read_aov(self, name: str, io: PassContext) -> AovImage:
        """Pixels of one of the AOVs this pass declared (by its declared name)."""
        raise KeyError(name)

    def release(self) -> None:
        """Free what the pass made outside its PassContext (the context frees the rest)."""


class FullScreenPass(RenderPass):
    """A pass that runs one fragment shader over the frame into its output ``out``: each
    input port is bound to the sampler ``u_<port>`` and each parameter to the uniform
    ``u_<name>`` (override ``uniforms`` to derive them). A post pass is a subclass naming its
    shader (found beside the module with ``shader_root``, else in shaders/), its Params and
    its AOV."""

    shader: ClassVar[str] = ""
    shader_root: ClassVar[Path | None] = None
    input_ports: ClassVar[tuple[Input, ...]] = (Input("source", description="image to process"),)
    output_format: ClassVar[TextureFormat] = TextureFormat(4, "f2")
    output_alias: ClassVar[str | None] = None
    aov: ClassVar[AovSpec | None] = None
    linear_inputs: ClassVar[frozenset[str]] = frozenset()  # ports sampled with filtering

    def reflect(self, features: SceneFeatures | None = None) -> Reflection:
        return Reflection(inputs=list(self.input_ports),
                          outputs=[Output("out", self.output_format, primary=True,
                                          alias=self.output_alias, description="the result")],
                          aovs=[self.aov] if self.aov else [])

    def defines(self) -> dict[str, object]:
        return {}

    def uniforms(self, io: PassContext) -> dict[str, object]:
        return {f"u_{name}": value for name, value in self.params.model_dump().items()}

    def setup(self, io: PassContext) -> None:
        program = io.program("fullscreen.vert", self.shader, self.defines(), root=self.shader_root)
        self.draw = io.fullscreen(program, io.output("out"))
        ctx = io.ctx
        self.linear = io.own(ctx.sampler(filter=(ctx.LINEAR, ctx.LINEAR), repeat_x=False,
                                         repeat_y=False)) if self.linear_inputs else None

    def execute(self, io: PassContext) -> None:
        program = self.draw.program
        for port in self.input_ports:
            texture = io.input(port.name)
            if texture is not None:
                sampler = self.linear if port.name in self.linear_inputs else None
                program.texture(f"u_{port.name}", texture, sampler=sampler)
        program.uniforms(**self.uniforms(io))
        self.draw.draw()

    def read_aov(self, name: str, io: PassContext) -> np.ndarray:
        channels = len(self.aov.channels) if self.aov else None
        return io.read(io.output("out"), components=channels)


def shading_defines(model: str) -> dict[str, object]:
    """Shader defines selecting a shading model (see shaders/common/lights.glsl)."""
    return {"BLINN_PHONG": int(model == "blinn_phong")}
