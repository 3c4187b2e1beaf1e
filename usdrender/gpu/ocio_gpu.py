"""OpenColorIO's generated GLSL on moderngl: the shader text of a processor, its LUT
textures (2D and 3D; 1D textures are disabled because moderngl has none) and uniforms."""

from __future__ import annotations

import moderngl
import numpy as np
import PyOpenColorIO as ocio

from usdrender.errors import InputError
from usdrender.gpu.binder import Program
from usdrender.gpu.shaders import ShaderError, strict_uniforms
from usdrender.scene.texture_colour import OCIO_ERRORS

FUNCTION = "ocio_display"
PREFIX = "ocio_"

FRAGMENT = """#version 430
// Display transform: OCIO's generated function applied to the tone-mapped image.
uniform sampler2D u_source;
out vec4 out_color;
{ocio}
void main() {{
    vec4 c = texelFetch(u_source, ivec2(gl_FragCoord.xy), 0);
    out_color = vec4({function}(vec4(c.rgb, 1.0)).rgb, 1.0);
}}
"""
VERTEX = """#version 430
void main() {
    vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
"""


def _filter(interpolation) -> tuple[int, int]:
    if interpolation == ocio.INTERP_NEAREST:
        return moderngl.NEAREST, moderngl.NEAREST
    return moderngl.LINEAR, moderngl.LINEAR


class OcioGpuProgram:
    """A full-screen program that applies ``processor`` to the texture bound at unit 0."""

    def __init__(self, ctx: moderngl.Context, processor: ocio.Processor):
        desc = ocio.GpuShaderDesc.CreateShaderDesc(language=ocio.GPU_LANGUAGE_GLSL_4_0,
                                                   functionName=FUNCTION, resourcePrefix=PREFIX)
        desc.setAllowTexture1D(False)
        try:
            processor.getDefaultGPUProcessor().extractGpuShaderInfo(desc)
        except OCIO_ERRORS as exc:
            raise InputError(f"colour: OCIO cannot make a GPU shader of the display transform "
                             f"({exc}); display.gpu=false uses its CPU processor") from None
        self.text = FRAGMENT.format(ocio=desc.getShaderText(), function=FUNCTION)
        try:
            linked = ctx.program(vertex_shader=VERTEX, fragment_shader=self.text)
        except moderngl.Error as exc:
            raise ShaderError("OCIO GPU shader: " + " ".join(str(exc).split())) from None
        self.program = Program(linked, self.text, "OCIO display transform", strict_uniforms())
        self.textures: list[tuple[str, moderngl.Texture | moderngl.Texture3D]] = []
        for t in desc.getTextures():
            components = 1 if t.channel == ocio.GpuShaderDesc.TEXTURE_RED_CHANNEL else 3
            values = np.ascontiguousarray(t.getValues(), dtype=np.float32)
            tex = ctx.texture((t.width, t.height), components, values.tobytes(), dtype="f4")
            tex.filter = _filter(t.interpolation)
            tex.repeat_x = tex.repeat_y = False
            self.textures.append((t.samplerName, tex))
        for t in desc.get3DTextures():
            values = np.ascontiguousarray(t.getValues(), dtype=np.float32)
            edge = t.edgeLen
            tex = ctx.texture3d((edge, edge, edge), 3, values.tobytes(), dtype="f4")
            tex.filter = _filter(t.interpolation)
            tex.repeat_x = tex.repeat_y = tex.repeat_z = False
            self.textures.append((t.samplerName, tex))
        for name, uniform in desc.getUniforms():
            self._set_uniform(name, uniform)
        self.vao = ctx.vertex_array(self.program.mgl, [])

    def _set_uniform(self, name: str, u) -> None:
        if name not in self.program:
            return
        kind = u.type
        if kind == ocio.UNIFORM_DOUBLE:
            self.program[name].value = u.getDouble()
        elif kind == ocio.UNIFORM_BOOL:
            self.program[name].value = bool(u.getBool())
        elif kind == ocio.UNIFORM_FLOAT3:
            self.program[name].value = tuple(u.getFloat3())
        elif kind == ocio.UNIFORM_VECTOR_FLOAT:
            self.program[name].write(np.asarray(u.getVectorFloat(), np.float32).tobytes())
        elif kind == ocio.UNIFORM_VECTOR_INT:
            self.program[name].write(np.asarray(u.getVectorInt(), np.int32).tobytes())

    def render(self, source: moderngl.Texture) -> None:
        """Draw into the bound framebuffer."""
        self.program.texture("u_source", source)
        for sampler, tex in self.textures:
            self.program.texture(sampler, tex)
        self.vao.render(vertices=3)

    def release(self) -> None:
        for _, tex in self.textures:
            tex.release()
        self.vao.release()
        self.program.release()
