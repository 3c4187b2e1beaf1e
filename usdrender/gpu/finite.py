"""The HDR clamp of every shading pass (shaders/common/hdr_output.glsl) and the count of NaN
values it replaced, reset and read once per frame."""

from __future__ import annotations

import moderngl
import numpy as np

from usdrender.gpu.binder import BUFFER_BINDINGS

HDR_MAX = 4096.0  # shaders/common/hdr_output.glsl


class NonFiniteCounter:
    """One atomic counter the shading passes add to for every NaN they turn into 0. No other
    buffer takes its binding point, so it stays bound for passes that bind no scene storage
    (the bloom composite)."""

    def __init__(self, ctx: moderngl.Context):
        self.buffer = ctx.buffer(np.zeros(1, np.uint32).tobytes())
        self.bind()

    def bind(self) -> None:
        self.buffer.bind_to_storage_buffer(BUFFER_BINDINGS["NonFinite"])

    def take(self) -> int:
        """NaN writes since the last call (pixels times the passes that met them); resets."""
        count = int(np.frombuffer(self.buffer.read(), dtype=np.uint32)[0])
        if count:
            self.buffer.write(np.zeros(1, np.uint32).tobytes())
        return count

    def release(self) -> None:
        self.buffer.release()
