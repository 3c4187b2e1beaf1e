"""What outlives a graph: persistent textures (temporal history) and Resource outputs (shadow
maps, a dome's prefiltered maps), kept per (pass instance, name) for the session. One store
serves both, so every kept GL object is released and counted in one place."""

from __future__ import annotations

import moderngl

from usdrender.gpu.textures import TextureFormat, allocate
from usdrender.passes.base import Resource


class PersistentStore:
    def __init__(self, ctx: moderngl.Context, programs):
        self.ctx, self.programs = ctx, programs
        self._textures: dict[tuple[str, str], tuple[TextureFormat, tuple[int, int], moderngl.Texture]] = {}
        self._resources: dict[tuple[str, str], tuple[Resource, object]] = {}

    def texture(self, key: tuple[str, str], fmt: TextureFormat,
                frame_size: tuple[int, int]) -> tuple[moderngl.Texture, bool]:
        """The texture and whether it is new (its contents undefined); a new format or frame
        size replaces it."""
        held = self._textures.get(key)
        if held and held[0] == fmt and held[1] == frame_size:
            return held[2], False
        if held:
            held[2].release()
        tex = allocate(self.ctx, fmt, frame_size)
        self._textures[key] = (fmt, frame_size, tex)
        return tex, True

    def resource(self, key: tuple[str, str], spec: Resource):
        """The object kept for ``key``, made by ``spec.make`` the first time (or when another
        kind is asked for under the same key)."""
        held = self._resources.get(key)
        if held and held[0] == spec:
            return held[1]
        if held:
            held[1].release()
        obj = spec.make(self.ctx, self.programs)
        self._resources[key] = (spec, obj)
        return obj

    def resources(self) -> dict[tuple[str, str], object]:
        return {key: obj for key, (_, obj) in self._resources.items()}

    def invalidate(self) -> None:
        """Make every kept resource that caches its contents make them again at its next run
        (benchmarks time the work a moving camera would cause)."""
        for _, obj in self._resources.values():
            if hasattr(obj, "invalidate"):
                obj.invalidate()

    def gl_objects(self) -> list:
        kept = [tex for _, _, tex in self._textures.values()]
        for _, obj in self._resources.values():
            kept += obj.gl_objects()
        return kept

    def release(self) -> None:
        for _, _, tex in self._textures.values():
            tex.release()
        for _, obj in self._resources.values():
            obj.release()
        self._textures.clear()
        self._resources.clear()
