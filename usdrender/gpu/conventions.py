"""GL conventions shared by Python and GLSL, importable without GL (usdrender.gpu.depth)."""

# Reversed Z: window depth of the far plane and of empty pixels, and the depth test that keeps
# the nearest surface.
CLEAR_DEPTH = 0.0
DEPTH_FUNC = ">"
