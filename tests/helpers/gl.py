"""Counting GL objects: what a context makes from now on, and which of those are still alive
(for the tests that check graphs and sessions release everything they make)."""

from __future__ import annotations

CREATORS = ("texture", "texture_array", "texture3d", "texture_cube", "depth_texture", "buffer",
            "framebuffer", "renderbuffer", "vertex_array", "program", "compute_shader", "sampler",
            "query")


def track_gl_objects(ctx) -> list:
    """Record every GL object made through ``ctx`` from now on."""
    made = []
    for name in CREATORS:
        make = getattr(ctx, name)

        def tracked(*args, _make=make, **kwargs):
            obj = _make(*args, **kwargs)
            made.append(obj)
            return obj

        setattr(ctx, name, tracked)
    return made


def alive(objects) -> list:
    import moderngl

    return [o for o in objects if not isinstance(o.mglo, moderngl.mgl.InvalidObject)]
