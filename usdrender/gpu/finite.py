"""The HDR clamp of every shading pass (shaders/common/hdr_output.glsl) and the count of NaN
values it replaced, reset and read once per frame."""

from __future__ import annotations

import moderngl
import numpy as np

HDR_MAX = 4096.0  # shaders/common/hdr_output.glsl
NONFINITE_BINDING = 31  # SSBO binding of the counter (hdr_output.glsl), far from the scene's 0-8


class NonFiniteCounter:
    """One atomic counter the shading passes add to for every NaN they turn into 0."""

    def __init__(self, ctx: moderngl.Context):
        self.buffer = ctx.buffer(np.zeros(1, np.uint32).tobytes())
        self.bind()

    def bind(self) -> None:
        self.buffer.bind_to_storage_buffer(NONFINITE_BINDING)

    def take(self) -> int:
        """NaN writes since the last call (pixels times the passes that met them); resets."""
        count = int(np.frombuffer(self.buffer.read(), dtype=np.uint32)[0])
        if count:
            self.buffer.write(np.zeros(1, np.uint32).tobytes())
        return count

    def release(self) -> None:
        self.buffer.release()
