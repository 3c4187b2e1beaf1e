"""The render-pass plugin API, in the spirit of Falcor's RenderPass::reflect() and Frostbite's
FrameGraph: a pass declares its parameters, named input and output ports, the textures it
keeps for itself and the AOVs it can write. The frame graph (usdrender/framegraph/) wires
ports, allocates, checks memory for and releases everything; passes never reach into each
other.

Nothing here makes GL calls, so pipelines are validated and passes listed without a context.
GL reaches a pass only through the PassContext given to its ``setup``, ``execute`` and
``read_aov``; its protocol below is all a pass may rely on."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import UnionType
from typing import (
    TYPE_CHECKING,
    Annotated,
    Any,
    ClassVar,
    Literal,
    Protocol,
    Union,
    get_args,
    get_origin,
)

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationInfo, field_validator

from usdrender.gpu.formats import TextureFormat
from usdrender.scene.features import SceneFeatures

if TYPE_CHECKING:
    import moderngl

    from usdrender.gpu.binder import Program
    from usdrender.gpu.draw import FullScreen
    from usdrender.gpu.scene_buffers import GpuScene
    from usdrender.scene.camera import CameraData

REGISTRY: dict[str, type[RenderPass]] = {}

PREVIOUS = "previous"  # an input's default: the primary output of the nearest earlier pass


def _takes_bool(annotation) -> bool:
    if annotation in (bool, Any, object):
        return True
    return get_origin(annotation) is Literal and any(isinstance(v, bool)
                                                     for v in get_args(annotation))


def _number_kind(annotation) -> str | None:
    """'an integer' or 'a number' where ``annotation`` is numeric, else None."""
    if get_origin(annotation) is Literal:
        values = [v for v in get_args(annotation) if not isinstance(v, bool)]
        numbers = [v for v in values if isinstance(v, (int, float))]
        return None if not numbers else (
            "an integer" if all(isinstance(v, int) for v in numbers) else "a number")
    if isinstance(annotation, type) and not issubclass(annotation, bool):
        if issubclass(annotation, int):
            return "an integer"
        if issubclass(annotation, float):
            return "a number"
    return None


def _fits(annotation, value) -> bool:
    """Whether a container ``value`` could be an ``annotation`` (which union member to follow)."""
    origin = get_origin(annotation) or annotation
    if isinstance(value, (list, tuple)):
        return origin in (list, tuple, set, frozenset, Sequence)
    if isinstance(value, dict):
        return origin in (dict, Mapping) or (isinstance(origin, type)
                                             and issubclass(origin, BaseModel))
    return False


def bool_for_number(annotation, value) -> tuple[str, str, bool] | None:
    """Where in ``value`` a YAML boolean stands for a number of ``annotation`` (pydantic's lax
    mode takes true as 1): (path below value, 'an integer' or 'a number', the boolean); None
    if nowhere."""
    origin, args = get_origin(annotation), get_args(annotation)
    if origin is Annotated:
        return bool_for_number(args[0], value)
    if origin in (Union, UnionType):
        if isinstance(value, bool):
            if any(_takes_bool(m) for m in args):
                return None
            kinds = [k for k in map(_number_kind, args) if k]
            return ("", "a number" if "a number" in kinds else kinds[0], value) if kinds else None
        found = [bool_for_number(m, value) for m in args if _fits(m, value)]
        return found[0] if found and None not in found else None
    if isinstance(value, bool):
        kind = None if _takes_bool(annotation) else _number_kind(annotation)
        return ("", kind, value) if kind else None
    if isinstance(value, (list, tuple)) and _fits(annotation, value):
        if origin is tuple and args and args[-1] is not Ellipsis:
            items = zip(args, value, strict=False)
        else:
            items = ((args[0] if args else Any, v) for v in value)
        for i, (item, v) in enumerate(items):
            if (found := bool_for_number(item, v)) is not None:
                return (f"[{i}]{found[0]}", *found[1:])
    elif isinstance(value, dict) and _fits(annotation, value):
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            fields = {k: f.annotation for k, f in annotation.model_fields.items()}
        else:
            fields = {k: args[1] if len(args) == 2 else Any for k in value}
        for key, v in value.items():
            if key in fields and (found := bool_for_number(fields[key], v)) is not None:
                return (f".{key}{found[0]}", *found[1:])
    return None


def refuse_bools_for_numbers(model: type[BaseModel], value, field_name: str):
    """A before-validator's body: ``value`` unless a boolean stands for a number in it."""
    found = bool_for_number(model.model_fields[field_name].annotation, value)
    if found is None:
        return value
    path, kind, flag = found
    raise ValueError(f"{path.lstrip('.') + ': ' if path else ''}expected {kind}, not a boolean "
                     f"(got {str(flag).lower()})")


class PassParams(BaseModel):
    """Base for a pass's YAML parameters: unknown keys, NaN and infinity are errors, and so is
    a boolean where a number belongs (pydantic alone takes `samples: true` as 1)."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)

    @field_validator("*", mode="before")
    @classmethod
    def _no_bools_for_numbers(cls, value, info: ValidationInfo):
        return refuse_bools_for_numbers(cls, value, info.field_name)


@dataclass(frozen=True)
class Resource:
    """What a port carries when it is not one texture the graph allocates per frame (a set of
    shadow maps, a dome's prefiltered maps): an object ``make(ctx, programs)`` builds once per
    session and the session keeps across frames and graphs, by pass instance and port, until it
    closes. Its maker decides when its contents are stale."""

    kind: str
    make: Callable[..., Any]

    def bytes(self, width: int, height: int) -> int:
        return 0  # sized by the pass's parameters, not by the frame

    def describe(self) -> str:
        return self.kind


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
    default; ``alias`` is a second resource name for it (``lighting``, ``hdr.ssr``) that
    pipelines may wire by. A ``Resource`` format is kept by the session instead of being
    allocated per graph. An ``on_demand`` texture is allocated only where a live pass reads it
    (``context.output`` gives None elsewhere): a by-product the pass writes only when asked."""

    name: str
    format: TextureFormat | Resource
    primary: bool = False
    alias: str | None = None
    description: str = ""
    on_demand: bool = False


AovKind = Literal["colour", "data", "depth", "display"]


@dataclass(frozen=True)
class AovSpec:
    """An image a pass can write: its channels, kind (colour AOVs are tagged with the working
    colour space; display is the 8-bit PNG), precision and the RenderVar sourceNames that
    ask for it (besides its own name)."""

    name: str
    channels: tuple[str, ...]
    kind: AovKind = "colour"
    precision: Literal["half", "float", "uint8", "uint32"] = "half"
    sources: tuple[str, ...] = ()
    description: str = ""
    file: str | None = None  # None: NAME.exr
    # SSAA resolve: "box" averages each block (colour, display, AO); "nearest" keeps one sample,
    # since averaging depths, positions or normals across a silhouette invents surfaces (and
    # IDs); "rank" is Cryptomatte's ranking filter over (ID, weight) pairs per sample
    ssaa_filter: Literal["box", "nearest", "rank"] | None = None
    # the channels are lengths in the render's pixels (motion vectors): the SSAA resolve
    # divides them by its factor, so they are in the written image's pixels
    pixel_units: bool = False

    @property
    def filename(self) -> str:
        return self.file or f"{self.name}.exr"

    @property
    def resolve_filter(self) -> str:
        return self.ssaa_filter or ("box" if self.kind in ("colour", "display") else "nearest")

    def renamed(self, name: str) -> AovSpec:
        return AovSpec(name, self.channels, self.kind, self.precision, (), self.description,
                       self.file, self.ssaa_filter, self.pixel_units)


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
    """An image ready for a writer: float32 H x W x C pixels (top row first; uint32 for
    uint32 precision) and channels, and header attributes of its own (Cryptomatte's)."""

    name: str
    pixels: np.ndarray
    channels: tuple[str, ...]
    precision: str = "half"  # "half", "float", "uint8" or "uint32"
    metadata: dict = field(default_factory=dict)


class PassContext(Protocol):
    """What one pass instance sees of the frame: its wired inputs and outputs, the textures it
    declared, programs from the session's cache, and GL objects it makes through here, which
    are released with the graph."""

    ctx: moderngl.Context
    changed: bool  # set False by a pass whose run left its persistent outputs as they were

    @property
    def scene(self) -> GpuScene: ...  # the GPU scene; ``.scene`` is the extracted Scene
    @property
    def camera(self) -> CameraData: ...
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def size(self) -> tuple[int, int]: ...
    @property
    def colour(self) -> Any: ...  # the render's ColourManager
    @property
    def stats(self) -> dict: ...  # figures for render.json
    @property
    def features(self) -> SceneFeatures: ...
    @property
    def name(self) -> str: ...

    def input(self, port: str) -> Any: ...  # a texture or Resource object; None if unbound
    def output(self, port: str) -> Any: ...  # None for an on-demand output nothing reads
    def texture(self, name: str) -> moderngl.Texture: ...  # an internal or persistent texture
    def is_new(self, name: str) -> bool: ...  # a persistent texture's contents are undefined
    def program(self, vertex: str, fragment: str | None = None,
                defines: dict[str, object] | None = None, root: Path | None = None,
                includes: dict[str, str] | None = None) -> Program: ...
    def compute(self, name: str, defines: dict[str, object] | None = None,
                root: Path | None = None) -> Program: ...
    def ocio_program(self, processor) -> Any: ...
    def own(self, obj: Any) -> Any: ...
    def framebuffer(self, color_attachments=(), depth_attachment=None) -> moderngl.Framebuffer: ...
    def fullscreen(self, program: Program, target: moderngl.Texture,
                   *more: moderngl.Texture) -> FullScreen: ...
    def fullscreen_vao(self, program: Program) -> moderngl.VertexArray: ...
    def scene_vao(self, program: Program) -> moderngl.VertexArray: ...
    def material_program(self, fragment: str, defines: dict[str, object] | None = None
                         ) -> tuple[Program, moderngl.VertexArray, int]: ...
    def new_texture(self, size, components: int, data=None, dtype: str = "f1") -> moderngl.Texture: ...
    def buffer(self, data=None, reserve: int = 0) -> moderngl.Buffer: ...
    def draw_scene(self, program: Program, vao: moderngl.VertexArray,
                   commands: list[int] | None = None, textures: bool = True) -> None: ...
    # one program per material variant: ``select(variant)`` -> (program, vertex array), ready
    # to draw (passes/common/material_programs.py); ``opaque_only`` leaves out transparent draws
    def draw_materials(self, select, commands: list[int] | None = None,
                       opaque_only: bool = False) -> None: ...
    def read(self, texture: moderngl.Texture, components: int | None = None) -> np.ndarray: ...


class RenderPass:
    """One pass type: subclasses set ``type_name`` and ``Params`` and register themselves.
    Instances are cheap and GL-free until the graph calls ``setup``."""

    type_name: ClassVar[str] = ""
    Params: ClassVar[type[PassParams]] = PassParams
    renders_scene: ClassVar[bool] = False  # makes the first image of a chain (lighting, forward)
    draws_transparent: ClassVar[bool] = False  # draws the surfaces the G-buffer skips
    # reads Scene.motion (the scene at the shutter's open and close): a render extracts the
    # scene at those times only while such a pass is live (not culled)
    needs_motion: ClassVar[bool] = False
    # pass types whose outputs this one reads without the pipeline listing them (shadow maps,
    # the dome's maps): the pipeline adds an instance before the first pass that needs one
    requires: ClassVar[tuple[str, ...]] = ()
    # the parameter that holds the settings of each required pass added for this one
    required_keys: ClassVar[dict[str, str]] = {}
    # the parameter naming its AOV when the pipeline names it (a glsl pass's aov.name): such a
    # name is refused when another pass offers it or the writer reserves it, where a built-in
    # AOV replaces an earlier pass's of its name on purpose (fxaa's display)
    aov_name_key: ClassVar[tuple[str, ...] | None] = None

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
    def required_params(cls, type_name: str, params: PassParams) -> dict:
        """Parameters for the instance of ``type_name`` (one of ``requires``) added for a pass
        with ``params``: a shading pass's ``shadows`` key becomes its shadow maps' parameters."""
        return {}

    @classmethod
    def reads_required(cls, type_name: str, params: PassParams) -> bool:
        """Whether a pass with ``params`` reads ``type_name`` (one of ``requires``): none is
        added for a pass that does without it (the domes' visibility maps, occlusion off)."""
        return True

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
    def setup(self, context: PassContext) -> None:
        """Compile programs and make framebuffers; called once per graph."""

    def execute(self, context: PassContext) -> None:
        raise NotImplementedError

    def read_aov(self, name: str, context: PassContext) -> AovImage:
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

    def uniforms(self, context: PassContext) -> dict[str, object]:
        return {f"u_{name}": value for name, value in self.params.model_dump().items()}

    def setup(self, context: PassContext) -> None:
        program = context.program("fullscreen.vert", self.shader, self.defines(), root=self.shader_root)
        self.draw = context.fullscreen(program, context.output("out"))
        ctx = context.ctx
        self.linear = context.own(ctx.sampler(filter=(ctx.LINEAR, ctx.LINEAR), repeat_x=False,
                                         repeat_y=False)) if self.linear_inputs else None

    def execute(self, context: PassContext) -> None:
        program = self.draw.program
        for port in self.input_ports:
            texture = context.input(port.name)
            if texture is not None:
                sampler = self.linear if port.name in self.linear_inputs else None
                program.texture(f"u_{port.name}", texture, sampler=sampler)
        program.uniforms(**self.uniforms(context))
        self.draw.draw()

    def read_aov(self, name: str, context: PassContext) -> np.ndarray:
        channels = len(self.aov.channels) if self.aov else None
        return context.read(context.output("out"), components=channels)


def shading_defines(model: str) -> dict[str, object]:
    """Shader defines selecting a shading model (see shaders/common/lights.glsl)."""
    return {"BLINN_PHONG": int(model == "blinn_phong")}


__all__ = ["PREVIOUS", "REGISTRY", "AovImage", "AovSpec", "FullScreenPass", "Input", "Output",
           "PassContext", "PassParams", "Reflection", "RenderPass", "Resource", "SceneFeatures",
           "TextureFormat", "shading_defines"]
