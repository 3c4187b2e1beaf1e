"""Display transform through OpenColorIO: on the GPU with OCIO's generated GLSL (the default),
or with OCIO's CPU processor. The result stays float until the writer quantizes it, so SSAA
can filter it first."""

from __future__ import annotations

import numpy as np
from pydantic import Field

from usdrender.passes.base import AovSpec, Input, Output, PassParams, Reflection, RenderPass, TextureFormat

DISPLAY_AOV = AovSpec("display", ("R", "G", "B"), "display", "uint8", file="beauty.png",
                      description="display-referred 8-bit image through the OCIO view")


class DisplayPass(RenderPass):
    """The OCIO display/view transform of the tone-mapped image (beauty.png)."""

    type_name = "display"

    class Params(PassParams):
        gpu: bool = Field(True, description="OCIO's GLSL on the GPU; false: OCIO's CPU processor")

    def reflect(self, features=None) -> Reflection:
        return Reflection(
            inputs=[Input("source", description="tone-mapped image")],
            outputs=[Output("out", TextureFormat(4, "f4"), primary=True, alias="display",
                            description="display-referred image")],
            aovs=[DISPLAY_AOV])

    def setup(self, context) -> None:
        self.gpu = None
        if self.params.gpu:
            self.gpu = context.ocio_program(context.colour.processor)
            self.fbo = context.framebuffer([context.output("out")])
        context.stats["display"] = "ocio-gpu" if self.gpu else "ocio-cpu"

    def execute(self, context) -> None:
        if self.gpu is not None:
            self.fbo.use()
            context.ctx.enable_only(context.ctx.NOTHING)
            self.gpu.render(context.input("source"))
            return
        image = context.read(context.input("source"))
        rgb = context.colour.apply(image[..., :3])
        rgba = np.concatenate([rgb, np.ones(rgb.shape[:2] + (1,), np.float32)], -1)
        # back to GL's bottom-up row order
        context.output("out").write(np.ascontiguousarray(rgba[::-1], np.float32).tobytes())

    def read_aov(self, name: str, context) -> np.ndarray:
        return context.read(context.output("out"), components=3)
