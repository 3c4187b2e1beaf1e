"""Uploads a Scene into GPU buffers: one vertex/index buffer for all meshes, per-object,
material and light SSBOs, and an indirect command list so the whole scene is one draw call."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import moderngl
import numpy as np

from usdrender.gpu.binder import BUFFER_BINDINGS, Program
from usdrender.gpu.dome import DomeLighting
from usdrender.gpu.materials import MaterialTextures
from usdrender.scene import DISTANT, Scene
from usdrender.scene.camera import camera_position, projection_matrix, view_matrix
from usdrender.scene.materials import A_PRIMVAR_INPUTS, RGB_PRIMVAR_INPUTS, feed_bits

if TYPE_CHECKING:
    from usdrender.gpu.shaders import ProgramCache

# in_primvar: the vertex colour, rgb and a from the material's primvar readers (PrimvarSource)
VERTEX_LAYOUT = (("in_position", 3), ("in_normal", 3), ("in_uv", 2), ("in_primvar", 4))


def pack_materials(scene: Scene) -> np.ndarray:
    """(N, 24) float32 rows as shaders/common/scene.glsl's Material."""
    rows = []
    exposure = scene.camera.exposure_scale  # the camera's exposure scales all emitted light
    for m in scene.materials:
        rows.append([
            *m.diffuse_color, m.opacity,
            *(np.asarray(m.emissive_color) * exposure), m.ior,
            *m.specular_color, float(m.use_specular_workflow),
            m.metallic, m.roughness, m.clearcoat, m.clearcoat_roughness,
            m.occlusion, m.opacity_threshold, 0.0, 0.0,
            # small integers, exact in a float
            feed_bits(m.rgb_inputs, RGB_PRIMVAR_INPUTS), feed_bits(m.a_inputs, A_PRIMVAR_INPUTS),
            exposure, 0.0,
        ])
    return np.asarray(rows, dtype=np.float32)


def light_order(scene: Scene) -> np.ndarray:
    """Distant lights first (stable): every mode applies lights [0, distant_count) to every
    pixel and culls only the sphere lights after them."""
    return np.argsort(scene.lights.kind != DISTANT, kind="stable")


def pack_lights(scene: Scene) -> np.ndarray:
    """(N, 12) float32 rows as shaders/common/scene.glsl's Light, in light_order()."""
    lights = scene.lights
    n = len(lights)
    if n == 0:
        return np.zeros((1, 12), dtype=np.float32)
    rows = np.zeros((n, 12), dtype=np.float64)
    rows[:, 0:3] = lights.position
    rows[:, 3] = lights.kind
    rows[:, 4:7] = lights.direction
    rows[:, 7] = lights.radius
    rows[:, 8:11] = lights.color * (lights.radiant * scene.camera.exposure_scale)[:, None]
    return rows[light_order(scene)].astype(np.float32)


OBJECT_DTYPE = np.dtype([("model", "f4", (16,)), ("normal", "f4", (16,)), ("info", "u4", (4,))])


def pack_objects(scene: Scene):
    """Objects SSBO (one entry per mesh group and instance), the indirect draw commands (one
    per mesh group, instanceCount = instances, baseInstance = its first object) sorted by
    material, the (material, first command, count) runs drawn with each material bound, and
    (mesh index, group index) of every command."""
    objects, commands, materials, owners = [], [], [], []
    first_object = base_vertex = first_index = 0
    for mesh_index, mesh in enumerate(scene.meshes):
        inst = mesh.instances
        n = inst.shape[0]
        # USD row-vector matrices are already GL's column-major layout of the column-vector
        # matrix; the normal matrix inverse(M3)^T is stored the same way, as inverse(inst3)^T.
        model = inst.reshape(n, 16)
        normal = np.zeros((n, 4, 4))
        normal[:, :3, :3] = np.transpose(np.linalg.inv(inst[:, :3, :3]), (0, 2, 1))
        normal[:, 3, 3] = 1.0
        for group_index, group in enumerate(mesh.groups):
            block = np.zeros(n, dtype=OBJECT_DTYPE)
            block["model"] = model
            block["normal"] = normal.reshape(n, 16)
            block["info"] = (group.material, int(mesh.double_sided), group.primvars, 0)
            objects.append(block)
            commands.append((group.count * 3, n, first_index + group.start * 3, base_vertex,
                             first_object))
            materials.append(group.material)
            owners.append((mesh_index, group_index))
            first_object += n
        base_vertex += mesh.positions.shape[0]
        first_index += mesh.indices.size
    order = np.argsort(np.asarray(materials), kind="stable")
    sorted_materials = np.asarray(materials)[order]
    values, starts, counts = np.unique(sorted_materials, return_index=True, return_counts=True)
    runs = [(int(v), int(a), int(c)) for v, a, c in zip(values, starts, counts, strict=True)]
    return (np.concatenate(objects), np.asarray(commands, dtype=np.uint32)[order], runs,
            [owners[i] for i in order])


@dataclass
class CameraData:
    view: np.ndarray
    projection: np.ndarray
    position: np.ndarray
    near: float
    far: float
    clip_planes: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))  # world space

    @property
    def view_projection(self) -> np.ndarray:
        return self.projection @ self.view


def camera_data(scene: Scene, width: int, height: int, pixel_aspect: float = 1.0,
                conform: str = "expandAperture") -> CameraData:
    cam = scene.camera
    projection = projection_matrix(cam, width * pixel_aspect / height, conform)
    view = view_matrix(cam)
    # a camera-space plane q keeps q . (V p) >= 0, i.e. the world plane V^T q
    planes = np.asarray(cam.clipping_planes, dtype=np.float64).reshape(-1, 4) @ view
    return CameraData(view, projection, camera_position(cam), cam.near, cam.far, planes)


class GpuScene:
    """All buffers of one scene on one context; ``update`` re-uploads only what changed."""

    NAMES = ("vbo", "ibo", "object_ids", "commands", "objects", "materials", "lights")

    def __init__(self, ctx: moderngl.Context, scene: Scene, programs: ProgramCache | None = None):
        """``programs``: the session's cache, for the domes' prefilter (else a cache of its own)."""
        self.ctx = ctx
        self._bytes: dict[str, bytes] = {}
        self.textures = MaterialTextures(ctx, scene.texture_files)
        # the DomeLights' IBL is scene data like the material textures: every shading pass
        # (lighting, forward, transparent, ssr) binds it through DomeLighting.bind
        self.dome = DomeLighting(ctx, programs)
        self.update(scene)

    def _contents(self, scene: Scene) -> dict[str, bytes]:
        vertices = np.vstack([np.hstack([m.positions, m.normals, m.uvs, m.colors])
                              for m in scene.meshes])
        indices = np.concatenate([m.indices.reshape(-1) for m in scene.meshes])
        objects, commands, self.runs, self.command_owners = pack_objects(scene)
        return {
            "vbo": np.ascontiguousarray(vertices, dtype=np.float32).tobytes(),
            "ibo": indices.astype(np.uint32).tobytes(),
            # per-instance attribute: instance i of a command reads object baseInstance + i
            "object_ids": np.arange(len(objects), dtype=np.uint32).tobytes(),
            "commands": commands.tobytes(),
            "objects": objects.tobytes(),
            "materials": pack_materials(scene).tobytes(),
            "lights": pack_lights(scene).tobytes(),
        }

    def update(self, scene: Scene) -> list[str]:
        """Upload the buffers whose contents differ from the last upload; returns their names."""
        self.scene = scene
        changed = []
        for name, data in self._contents(scene).items():
            if self._bytes.get(name) == data:
                continue
            buffer = getattr(self, name, None)
            if buffer is None:
                setattr(self, name, self.ctx.buffer(data))
            else:
                if buffer.size != len(data):
                    buffer.orphan(len(data))
                buffer.write(data)
            self._bytes[name] = data
            changed.append(name)
        if "materials" in changed:
            self.textures.prepare(scene)
        if self.dome.update(scene):
            changed.append("dome")
        self.draw_count = len(self._bytes["commands"]) // 20
        self.light_count = len(scene.lights)
        self.distant_count = int(np.count_nonzero(scene.lights.kind == DISTANT))
        self.upload_bytes = sum(len(b) for b in self._bytes.values())
        return changed

    def bind_storage(self) -> None:
        """The scene's storage blocks (shaders/common/scene.glsl) at their BUFFER_BINDINGS."""
        for block, buffer in (("Objects", self.objects), ("Materials", self.materials),
                              ("Lights", self.lights)):
            buffer.bind_to_storage_buffer(BUFFER_BINDINGS[block])

    def vertex_array(self, program: Program) -> moderngl.VertexArray:
        # attributes a program does not use become padding in the format
        fmt, names = [], []
        for name, size in VERTEX_LAYOUT:
            if name in program:
                fmt.append(f"{size}f")
                names.append(name)
            else:
                fmt.append(f"{size * 4}x")
        return self.ctx.vertex_array(
            program.mgl,
            [(self.vbo, " ".join(fmt), *names), (self.object_ids, "1u /i", "in_object")],
            index_buffer=self.ibo, index_element_size=4,
        )

    def draw(self, program: Program, vao: moderngl.VertexArray) -> None:
        """The whole scene: one multi-draw per material, with that material's textures bound."""
        self.bind_storage()
        for material, first, count in self.runs:
            self.textures.bind(program, material)
            vao.render_indirect(self.commands, mode=moderngl.TRIANGLES, count=count, first=first)

    def draw_commands(self, program: Program, vao: moderngl.VertexArray, commands: list[int]) -> None:
        """Single commands in the given order (for sorted transparent draws)."""
        self.bind_storage()
        for c in commands:
            mesh, group = self.command_owners[c]
            self.textures.bind(program, self.scene.meshes[mesh].groups[group].material)
            vao.render_indirect(self.commands, mode=moderngl.TRIANGLES, count=1, first=c)

    def release(self) -> None:
        for name in self.NAMES:
            getattr(self, name).release()
        self.textures.release()
        self.dome.release()
