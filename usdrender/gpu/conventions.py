"""GL conventions shared by Python and GLSL, importable without GL (usdrender.gpu.depth)."""

import numpy as np

# Reversed Z: window depth of the far plane and of empty pixels, and the depth test that keeps
# the nearest surface.
CLEAR_DEPTH = 0.0
DEPTH_FUNC = ">"


def gl_matrix(m: np.ndarray) -> bytes:
    """Bytes of a column-vector-convention matrix as GLSL's column-major mat4 expects."""
    return np.ascontiguousarray(m.T, dtype=np.float32).tobytes()
