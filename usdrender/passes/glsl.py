"""User passes declared in YAML: a fragment shader drawn over the frame, or a compute shader
dispatched over it, with named inputs, outputs of a given format, uniforms typed from their
YAML values and an optional AOV. No Python needed:

    - name: vignette
      type: glsl
      shader: shaders/vignette.frag     # relative to the YAML file
      inputs: {source: bloom}
      outputs: {out: {format: rgba16f}}
      uniforms: {strength: 0.6}         # the uniform u_strength; --set vignette.strength=0.8
      aov: {name: vignette, kind: colour}

Inputs are bound to the samplers ``u_<port>``; a fragment shader writes its outputs in the
order they are listed (``layout(location = i)``), a compute shader to the images
``u_<output>``. The shader may include the project's files (``common/view_space.glsl``, ...)
and read the frame uniforms listed in FRAME_UNIFORMS."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationInfo,
    field_validator,
    model_validator,
)

from usdrender.errors import InputError, PassParamError
from usdrender.passes.base import (
    AovSpec,
    Input,
    Output,
    PassParams,
    Reflection,
    RenderPass,
    TextureFormat,
)
from usdrender.yaml_safe import MAX_SHADER_BYTES, UnreadableFile, read_limited, utf8_text

FORMATS = {
    "r8": (1, "f1"), "rg8": (2, "f1"), "rgba8": (4, "f1"),
    "r16f": (1, "f2"), "rg16f": (2, "f2"), "rgba16f": (4, "f2"),
    "r32f": (1, "f4"), "rg32f": (2, "f4"), "rgba32f": (4, "f4"),
}
# What every user shader may declare and read; the pass sets those it declares.
FRAME_UNIFORMS = ("u_size", "u_view", "u_projection", "u_view_projection",
                  "u_inverse_view_projection", "u_camera_position", "u_near", "u_far", "u_frame")
UniformValue = bool | int | float | list[int | float]
NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
# What GL 4.3 guarantees every driver: colour attachments and draw buffers (8 on llvmpipe),
# compute image uniforms, invocations per work group; a context's own limits are checked too.
MAX_OUTPUTS = 8
MAX_WORKGROUP = 1024
_GL_FLOAT, _GL_INT, _GL_UINT, _GL_BOOL = 0x1406, 0x1404, 0x1405, 0x8B56
_VECTORS = {0x8B50: ("float", 2), 0x8B51: ("float", 3), 0x8B52: ("float", 4),
            0x8B53: ("int", 2), 0x8B54: ("int", 3), 0x8B55: ("int", 4)}


class OutputDecl(BaseModel):
    model_config = ConfigDict(extra="forbid")

    format: Literal[tuple(FORMATS)] = Field("rgba16f", description=", ".join(FORMATS))
    scale: int = Field(1, ge=1, le=16, description="1/scale of the frame's size")


class AovDecl(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: str = Field(pattern=r"^[A-Za-z_][A-Za-z0-9_.]*$")
    kind: Literal["colour", "data"] = "colour"
    output: str | None = Field(None, description="which output (default: the first)")
    channels: list[str] | None = Field(None, description="default: R G B A, cut to the format")


class GlslParams(PassParams):
    shader: str | None = Field(None, description="fragment shader file, relative to the YAML file")
    compute: str | None = Field(None, description="compute shader file (instead of shader)")
    workgroup: tuple[int, int] = Field((8, 8), description="compute: the shader's local size")
    outputs: dict[str, OutputDecl] = Field(default_factory=lambda: {"out": OutputDecl()})
    uniforms: dict[str, UniformValue] = Field(default_factory=dict,
                                              description="u_<name> = value; type from the value")
    aov: AovDecl | None = None
    defines: dict[str, int | float | str] = Field(default_factory=dict)
    chain: bool = Field(True, description=("its first output is the image the next pass reads by "
                                           "default; false for a side view (a heat map)"))
    root: str = Field("", description="folder the shader paths are relative to (set on load)")

    @field_validator("workgroup")
    @classmethod
    def _workgroup_fits(cls, v):
        x, y = v
        if not (1 <= x <= MAX_WORKGROUP and 1 <= y <= MAX_WORKGROUP and x * y <= MAX_WORKGROUP):
            raise ValueError(f"each side is 1 to {MAX_WORKGROUP} and x * y at most "
                             f"{MAX_WORKGROUP}, the invocations GL guarantees (got [{x}, {y}])")
        return v

    @field_validator("outputs")
    @classmethod
    def _outputs_fit(cls, v, info: ValidationInfo):
        if not 1 <= len(v) <= MAX_OUTPUTS:
            raise ValueError(f"a glsl pass has 1 to {MAX_OUTPUTS} outputs, the colour attachments "
                             f"(and compute image units) GL guarantees (got {len(v)})")
        bad = [name for name in v if not NAME.match(name)]
        if bad:
            raise ValueError(f"output names are letters, digits and _, as they name GLSL images "
                             f"and resources (got {bad[0]!r})")
        scales = {name: o.scale for name, o in v.items()}
        if info.data.get("compute") is None and len(set(scales.values())) > 1:
            raise ValueError("a fragment shader draws all its outputs in one framebuffer, so they "
                             "need one scale (got " + ", ".join(f"{k}: {s}" for k, s in
                                                                scales.items()) + ")")
        return v

    @model_validator(mode="after")
    def _one_shader(self):
        if (self.shader is None) == (self.compute is None):
            raise ValueError("give exactly one of shader (fragment) or compute")
        if self.aov and self.aov.output and self.aov.output not in self.outputs:
            raise ValueError(f"aov.output {self.aov.output!r} is not one of the outputs "
                             f"({', '.join(self.outputs)})")
        return self


def _check_source(path: Path, key: str) -> None:
    """The shader file is a regular file of UTF-8 text within the size limit: checked while
    validating, so the error names the YAML's line (its includes are checked when compiled)."""
    try:
        utf8_text(read_limited(path, MAX_SHADER_BYTES, "shader files"), str(path))
    except UnreadableFile as exc:
        if exc.reason == "no such file":
            raise ValueError(f"{key}: no such file {path}") from None
        raise ValueError(f"{key}: {exc}") from None
    except InputError as exc:  # not UTF-8
        raise ValueError(f"{key}: {exc}") from None


def _channels(aov: AovDecl, components: int) -> tuple[str, ...]:
    if aov.channels:
        return tuple(aov.channels)
    if components == 1 and aov.kind == "data":
        return (aov.name.split(".")[-1],)
    return ("R", "G", "B", "A")[:components]


_RANGES = {"int": (-(2**31), 2**31 - 1), "uint": (0, 2**32 - 1)}
_FLOAT_MAX = 3.4028234663852886e38  # a larger value would be inf in the shader


def _fits(value: Any, kind: str) -> bool:
    """``value`` is a number GL's ``kind`` (int, uint, float) holds; a boolean is not one."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    if kind == "float":
        return abs(value) <= _FLOAT_MAX
    low, high = _RANGES[kind]
    return isinstance(value, int) and low <= value <= high


def _range(kind: str) -> str:
    return "3.4e38 at most" if kind == "float" else "{} to {}".format(*_RANGES[kind])


def _type_error(name: str, value: Any, gl_type: int) -> str | None:
    """Why ``value`` cannot set a uniform of GL type ``gl_type`` (None: it can)."""
    if gl_type == _GL_BOOL:
        ok, want, kind = isinstance(value, bool), "a bool", None
    elif gl_type in (_GL_INT, _GL_UINT, _GL_FLOAT):
        kind = {_GL_INT: "int", _GL_UINT: "uint", _GL_FLOAT: "float"}[gl_type]
        ok, want = _fits(value, kind), f"{'an' if kind == 'int' else 'a'} {kind}"
    elif gl_type in _VECTORS:
        kind, n = _VECTORS[gl_type]
        ok = isinstance(value, list) and len(value) == n and all(_fits(v, kind) for v in value)
        want = f"{'an i' if kind == 'int' else 'a '}vec{n}"
    else:
        return (f"uniform {name} has a type YAML values cannot set (bool, int, uint, float, "
                "vec2 to vec4 and ivec2 to ivec4 can be)")
    if ok:
        return None
    vector = gl_type in _VECTORS
    if isinstance(value, list) != vector or (vector and len(value) != _VECTORS[gl_type][1]):
        return f"uniform {name} is {want} in the shader, not {value!r}"
    numbers = value if vector else [value]
    number = int if kind in _RANGES else (int, float)
    out_of_range = kind is not None and all(isinstance(v, number) and not isinstance(v, bool)
                                            for v in numbers)  # the right type, too large
    hint = f" ({'each ' if vector else ''}{kind}: {_range(kind)})" if out_of_range else ""
    return f"uniform {name} is {want} in the shader, not {value!r}{hint}"


class GlslPass(RenderPass):
    """A user's fragment or compute shader from the YAML: inputs as samplers u_<port>,
    outputs of a given format, uniforms from their YAML values, an optional AOV."""

    type_name = "glsl"
    Params = GlslParams
    aov_name_key = ("aov", "name")

    @classmethod
    def example(cls) -> GlslPass:
        return cls(GlslParams.model_construct(**{**{k: f.get_default(call_default_factory=True)
                                                    for k, f in GlslParams.model_fields.items()},
                                                 "shader": "SHADER.frag"}))

    @classmethod
    def resolve_files(cls, params: GlslParams, folder: Path) -> GlslParams:
        root = Path(params.root) if params.root else folder
        for key in ("shader", "compute"):
            name = getattr(params, key)
            if name is not None:
                _check_source(root / name, key)
        return params.model_copy(update={"root": str(root.resolve())})

    @classmethod
    def param_path(cls, params: dict, key: str) -> tuple[str, ...]:
        """`--set NAME.strength=...` sets the uniform strength."""
        uniforms = params.get("uniforms")
        if key not in GlslParams.model_fields and isinstance(uniforms, dict) and key in uniforms:
            return ("uniforms", key)
        return (key,)

    @property
    def source(self) -> str:
        return self.params.shader or self.params.compute

    def reflect(self, features=None) -> Reflection:
        p = self.params
        outputs = [Output(name, TextureFormat(*FORMATS[o.format], scale=o.scale),
                          primary=i == 0 and p.chain,
                          description=f"{o.format} output of {self.source}")
                   for i, (name, o) in enumerate(p.outputs.items())]
        aovs = []
        if p.aov:
            first = p.aov.output or next(iter(p.outputs))
            components = FORMATS[p.outputs[first].format][0]
            aovs = [AovSpec(p.aov.name, _channels(p.aov, components), p.aov.kind,
                            description=f"output {first} of {self.source}")]
        return Reflection(inputs=[Input(port, ()) for port in self.wired], outputs=outputs,
                          aovs=aovs)

    # -- GL ------------------------------------------------------------------------------------
    def precompile(self, programs) -> None:
        self.compile(programs)

    def compile(self, programs) -> object:
        """Compile (and check the uniforms' types) without a scene: done before any stage is
        opened, so a user's error names the user's file and line first. ``programs``: the
        session's ProgramCache or a PassContext."""
        from usdrender.gpu.shaders import UserShaderError  # GL: imported only once it is needed

        p = self.params
        self._check_gl_limits(programs.ctx.info)
        root = Path(p.root) if p.root else None
        defines = dict(p.defines)
        try:
            program = (programs.compute(p.compute, defines, root) if p.compute else
                       programs.program("fullscreen.vert", p.shader, defines, root))
        except UserShaderError as exc:
            raise PassParamError(("compute" if p.compute else "shader",), str(exc)) from None
        def declares(uniform: str) -> bool:  # linked, or declared and dropped as unused
            return uniform in program or uniform in program.declared

        for port in self.wired:  # execute binds each wired input to its sampler
            if not declares(f"u_{port}"):
                raise PassParamError(("inputs", port), f"{self.source} declares no sampler u_{port} "
                                     f"for the input {port}")
        for output in p.outputs if p.compute else ():  # and each output of a compute shader
            if not declares(f"u_{output}"):
                raise PassParamError(("outputs", output), f"{self.source} declares no image "
                                     f"u_{output} for the output {output}")
        for name, value in p.uniforms.items():
            uniform = f"u_{name}"
            if uniform not in program:
                if uniform in program.declared:
                    continue  # declared, unused: the compiler dropped it
                raise PassParamError(("uniforms", name), f"{self.source} declares no uniform {uniform}")
            problem = _type_error(uniform, value, program[uniform].gl_type)
            if problem:
                raise PassParamError(("uniforms", name), f"{self.source}: {problem}")
        return program

    def _check_gl_limits(self, info: dict) -> None:
        """The context's own limits: validation allowed what GL 4.3 guarantees, and a driver
        may only offer more, but a context that offers less would fail obscurely."""
        p = self.params
        if p.compute is None:
            limit = min(info.get("GL_MAX_COLOR_ATTACHMENTS", MAX_OUTPUTS),
                        info.get("GL_MAX_DRAW_BUFFERS", MAX_OUTPUTS))
            if len(p.outputs) > limit:
                raise PassParamError(("outputs",), f"{len(p.outputs)} outputs, over the {limit} colour "
                                     "attachments of this GL (GL_MAX_COLOR_ATTACHMENTS, "
                                     "GL_MAX_DRAW_BUFFERS)")
            return
        x, y = p.workgroup
        sizes = info.get("GL_MAX_COMPUTE_WORK_GROUP_SIZE", (MAX_WORKGROUP,) * 3)
        invocations = info.get("GL_MAX_COMPUTE_WORK_GROUP_INVOCATIONS", MAX_WORKGROUP)
        if x > sizes[0] or y > sizes[1] or x * y > invocations:
            raise PassParamError(("workgroup",), f"[{x}, {y}] is over this GL's work group limits "
                                 f"({sizes[0]} x {sizes[1]}, {invocations} invocations)")

    def setup(self, context) -> None:
        self.program = self.compile(context)
        targets = [context.output(name) for name in self.params.outputs]
        if self.params.compute is None:
            self.fbo = context.framebuffer(targets)
            self.vao = context.fullscreen_vao(self.program)
        self.frame = 0

    def execute(self, context) -> None:
        from usdrender.gpu.conventions import gl_matrix

        prog, cam = self.program, context.camera
        for port in self.wired:
            prog.texture(f"u_{port}", context.input(port))
        frame = {"u_size": (float(context.width), float(context.height)), "u_view": gl_matrix(cam.view),
                 "u_projection": gl_matrix(cam.projection),
                 "u_view_projection": gl_matrix(cam.view_projection),
                 "u_inverse_view_projection": gl_matrix(np.linalg.inv(cam.view_projection)),
                 "u_camera_position": tuple(float(c) for c in cam.position),
                 "u_near": float(cam.near), "u_far": float(cam.far), "u_frame": self.frame}
        prog.uniforms(**{k: v for k, v in frame.items() if k in prog.declared})
        for name, value in self.params.uniforms.items():
            if f"u_{name}" in prog:
                prog.set(f"u_{name}", tuple(value) if isinstance(value, list) else value)
        ctx = context.ctx
        ctx.enable_only(ctx.NOTHING)
        if self.params.compute is not None:
            for name in self.params.outputs:
                prog.image(f"u_{name}", context.output(name), read=False, write=True)
            w, h = context.output(next(iter(self.params.outputs))).size
            gx, gy = self.params.workgroup
            prog.run(-(-w // gx), -(-h // gy), 1)
            ctx.memory_barrier()
        else:
            self.fbo.use()
            ctx.viewport = (0, 0, *context.output(next(iter(self.params.outputs))).size)
            self.vao.render(vertices=3)
        self.frame += 1

    def read_aov(self, name: str, context) -> np.ndarray:
        aov = self.params.aov
        output = aov.output or next(iter(self.params.outputs))
        return context.read(context.output(output))
