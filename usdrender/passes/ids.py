"""The ids pass: primId, instanceId and elementId AOVs (uint32, with Hydra Storm's meanings)
and Cryptomatte's CryptoObject, CryptoMaterial and CryptoAsset, from one draw of the scene into
uint32 targets. Culled, so free, unless one of its AOVs is asked for."""

from __future__ import annotations

import numpy as np

from usdrender.gpu.binder import BUFFER_BINDINGS
from usdrender.gpu.conventions import CLEAR_DEPTH, DEPTH_FUNC
from usdrender.passes.base import AovImage, AovSpec, Output, PassParams, Reflection, RenderPass, TextureFormat
from usdrender.passes.common.cryptomatte import float_bits, header, murmur3_32, rank_channels
from usdrender.scene.transparency import transparent_commands

ID_TARGET = TextureFormat(4, "u4")  # primId, instanceId, elementId, CryptoObject
NAME_TARGET = TextureFormat(4, "u4")  # CryptoMaterial, CryptoAsset, opacity bits, 0
ID_AOVS = {"primId": 0, "instanceId": 1, "elementId": 2}
CRYPTO_LAYERS = {"CryptoObject": (0, 3), "CryptoMaterial": (1, 0), "CryptoAsset": (1, 1)}
OBJECT_ID_DTYPE = np.dtype([("ids", "u4", (4,)), ("names", "u4", (4,))])


class IdTables:
    """The scene's per-object IDs as the ObjectIds and TriangleFaces storage buffers want them
    (in GpuScene's object order: mesh, then group, then instance), and the tables naming them."""

    def __init__(self):
        self._hashes: dict[str, int] = {}

    def hash(self, name: str) -> int:
        found = self._hashes.get(name)
        if found is None:
            found = self._hashes[name] = murmur3_32(name.encode("utf-8"))
        return found

    def build(self, scene) -> tuple[np.ndarray, np.ndarray]:
        rows, faces = [], []
        self.prims: dict[int, str] = {}
        self.names = {"CryptoObject": set(), "CryptoMaterial": set(), "CryptoAsset": set()}
        triangle_base = 0
        for mesh in scene.meshes:
            n = mesh.instances.shape[0]
            names = mesh.names or ((mesh.path, mesh.path),)
            index = mesh.name_index if mesh.name_index is not None else np.zeros(n, np.int32)
            prim_hash = np.array([self.hash(p) for p, _ in names], np.uint32)
            prim_bits = np.array([float_bits(int(h)) for h in prim_hash], np.uint32)
            asset_bits = np.array([float_bits(self.hash(a)) for _, a in names], np.uint32)
            prim_id = np.where(prim_hash == 0, 1, prim_hash)[index]  # 0 is "no prim"
            for (path, asset), pid in zip(names, np.where(prim_hash == 0, 1, prim_hash), strict=True):
                self.prims[int(pid)] = path
                self.names["CryptoObject"].add(path)
                self.names["CryptoAsset"].add(asset)
            labels = mesh.instance_labels if mesh.instance_labels is not None else np.full(n, -1)
            for group in mesh.groups:
                material = scene.materials[group.material].path
                self.names["CryptoMaterial"].add(material)
                block = np.zeros(n, dtype=OBJECT_ID_DTYPE)
                block["ids"][:, 0] = prim_id
                block["ids"][:, 1] = labels + 1  # 0: not instanced
                block["ids"][:, 2] = triangle_base + group.start
                block["names"][:, 0] = prim_bits[index]
                block["names"][:, 1] = float_bits(self.hash(material))
                block["names"][:, 2] = asset_bits[index]
                rows.append(block)
            count = mesh.indices.shape[0]
            faces.append(np.arange(count) if mesh.tri_face is None else mesh.tri_face)
            triangle_base += count
        objects = np.concatenate(rows) if rows else np.zeros(1, OBJECT_ID_DTYPE)
        face_table = np.concatenate(faces).astype(np.uint32) if faces else np.zeros(1, np.uint32)
        return objects, face_table


class IdsPass(RenderPass):
    """Draws the scene once more into uint32 targets: per sample the nearest opaque surface's
    prim, instance and face, the Cryptomatte IDs of its prim, material and asset, and the
    nearest transparent surface in front with its opacity. Its AOVs: primId, instanceId,
    elementId (uint32; render.json's ``ids`` names them) and CryptoObject, CryptoMaterial,
    CryptoAsset (Cryptomatte 1.2, ranked over the ssaa x ssaa samples of each pixel)."""

    type_name = "ids"

    class Params(PassParams):
        ranks: int = 6  # the specification's suggested default: 6 ranks in 3 RGBA layers

    def reflect(self, features=None) -> Reflection:
        transparent = features is None or not features.transparent_opaque
        internal = {"depth": TextureFormat(1, "f4", depth=True)}
        if transparent:
            internal.update({"front_ids": ID_TARGET, "front_names": NAME_TARGET})
        descriptions = {
            "primId": "the prim drawn in the pixel (render.json ids.primId names it), 0: none",
            "instanceId": "its instance (render.json ids.instanceId names it), 0: not instanced",
            "elementId": "its face index in the authored mesh (read with primId)"}
        aovs = [AovSpec(name, (name,), "data", "uint32", description=text)
                for name, text in descriptions.items()]
        aovs += [AovSpec(layer, rank_channels(layer, self.params.ranks), "data", "float",
                         ssaa_filter="rank", description=f"Cryptomatte {layer}: {what}")
                 for layer, what in (("CryptoObject", "prim paths"),
                                     ("CryptoMaterial", "bound material paths"),
                                     ("CryptoAsset", "nearest ancestor with a kind"))]
        return Reflection(outputs=[Output("ids", ID_TARGET, description="per-sample IDs"),
                                   Output("names", NAME_TARGET, description="Cryptomatte IDs")],
                          internal=internal, aovs=aovs)

    def setup(self, context) -> None:
        self.program, self.vao, self.graph_cases = context.material_program("ids.frag")
        depth = context.texture("depth")
        self.fbo = context.framebuffer([context.output("ids"), context.output("names")], depth)
        self.front_fbo = self.front_clear = None
        if not context.features.transparent_opaque:
            front = [context.texture("front_ids"), context.texture("front_names")]
            self.front_fbo = context.framebuffer(front, depth)
            self.front_clear = context.framebuffer(front)  # clears them, not the opaque depth
        self.tables = IdTables()
        self._generation = None
        self._cache = None
        self.object_ids = self.faces = None

    def _upload(self, context) -> None:
        gpu = context.scene
        if self._generation == gpu.generation and self.object_ids is not None:
            return
        objects, faces = self.tables.build(gpu.scene)
        for name, data in (("object_ids", objects), ("faces", faces)):
            buffer = getattr(self, name)
            if buffer is None or buffer.size != data.nbytes:
                if buffer is not None:
                    buffer.release()
                buffer = self.ctx.buffer(reserve=data.nbytes)
                setattr(self, name, buffer)
            buffer.write(data.tobytes())
        self._generation = gpu.generation
        self.front_commands = transparent_commands(gpu.scene, gpu.command_owners) \
            if self.front_fbo is not None else []

    def execute(self, context) -> None:
        ctx = self.ctx = context.ctx
        self._cache = None
        self._upload(context)
        self.object_ids.bind_to_storage_buffer(BUFFER_BINDINGS["ObjectIds"])
        self.faces.bind_to_storage_buffer(BUFFER_BINDINGS["TriangleFaces"])
        ctx.enable_only(ctx.DEPTH_TEST)
        ctx.depth_func = DEPTH_FUNC
        self.program.set("u_transparent_opaque", context.features.transparent_opaque)
        context.scene.graphs.check(self.graph_cases)
        self.fbo.use()
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=CLEAR_DEPTH)
        self.program.set("u_layer", 0)
        context.draw_scene(self.program, self.vao)
        if self.front_fbo is not None:
            self.front_clear.clear(0.0, 0.0, 0.0, 0.0)
            if self.front_commands:  # tested against the opaque depth: the nearest in front
                self.front_fbo.use()
                self.program.set("u_layer", 1)
                context.draw_scene(self.program, self.vao, commands=self.front_commands)
        ctx.disable(ctx.DEPTH_TEST)
        context.stats["ids"] = {"primId": {str(k): v for k, v in sorted(self.tables.prims.items())}}

    def _read(self, context) -> dict:
        if self._cache is None:
            read = {"ids": context.output("ids"), "names": context.output("names")}
            if self.front_fbo is not None:
                read.update(front_ids=context.texture("front_ids"),
                            front_names=context.texture("front_names"))
            self._cache = {k: uint_pixels(t) for k, t in read.items()}
        return self._cache

    def read_aov(self, name: str, context) -> np.ndarray | AovImage:
        d = self._read(context)
        if name in ID_AOVS:
            ids = d["ids"]
            if "front_ids" in d:  # the nearest surface: a transparent one where it is in front
                ids = np.where((d["front_ids"][..., :1] != 0), d["front_ids"], ids)
            image = np.ascontiguousarray(ids[..., ID_AOVS[name]:ID_AOVS[name] + 1])
            if name == "instanceId":
                self._name_instances(context, image)
            return image
        target, channel = CRYPTO_LAYERS[name]
        key = ("ids", "names")[target]
        back = d[key][..., channel]
        samples = np.zeros(back.shape + (4,), np.float32)
        bits = samples.view(np.uint32)
        if "front_ids" in d:
            front = d["front_" + key][..., channel]
            alpha = np.where(front != 0, d["front_names"][..., 2].view(np.float32), 0.0)
            bits[..., 0], samples[..., 1] = front, alpha
            bits[..., 2], samples[..., 3] = back, np.where(back != 0, 1.0 - alpha, 0.0)
        else:
            bits[..., 0], samples[..., 1] = back, (back != 0)
        return AovImage(name, samples, ("id0", "coverage0", "id1", "coverage1"), "float",
                        metadata=header(name, self.tables.names[name]))

    def _name_instances(self, context, image: np.ndarray) -> None:
        """render.json's ids.instanceId: every instance ID in the image, named."""
        labels = context.scene.scene.instance_labels
        seen = np.unique(image)
        named = {str(int(i)): labels.name(int(i) - 1) for i in seen if i != 0 and labels is not None}
        context.stats.setdefault("ids", {})["instanceId"] = named

    def release(self) -> None:
        for buffer in (self.object_ids, self.faces):
            if buffer is not None:
                buffer.release()
        self.object_ids = self.faces = None


def uint_pixels(texture) -> np.ndarray:
    """A uint32 texture's texels as they are, top row first (read_texture gives floats)."""
    data = np.frombuffer(texture.read(), dtype=np.uint32)
    return np.ascontiguousarray(data.reshape(texture.height, texture.width, texture.components)[::-1])
