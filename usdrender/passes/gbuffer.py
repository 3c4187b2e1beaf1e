"""Geometry pass: rasterizes the scene once into a lean G-buffer (multiple render targets)."""

from __future__ import annotations

import numpy as np

from usdrender.gpu.conventions import CLEAR_DEPTH, DEPTH_FUNC
from usdrender.passes.base import AovSpec, Input, Output, PassParams, Reflection, RenderPass, TextureFormat
from usdrender.passes.common.material_programs import MaterialPrograms

# See shaders/common/gbuffer.glsl for the packing; the numpy twins below decode it.
TARGETS = {
    "depth": TextureFormat(1, "f4", depth=True),
    "normal_material": TextureFormat(4, "u2"),
    "albedo_roughness": TextureFormat(4, "nu2"),
}
# Added only when a material textures an input the two lean targets lack, or reads it from a
# primvar (usdrender.scene.features.needs_extended).
EXTENDED = {
    "emissive_occlusion": TextureFormat(4, "f2"),
    "specular_ior": TextureFormat(4, "f2"),
    "clearcoat": TextureFormat(2, "f2"),
}
OCT_SCALE = 2**18 - 1
METALLIC_SCALE = 2**12 - 1


def gbuffer_inputs(*names: str) -> list[Input]:
    """Input ports reading G-buffer targets (the gbuffer instance's by default); the extended
    targets are optional: a scene whose materials need none has none."""
    ports = []
    for name in names or (*TARGETS, *EXTENDED):
        ports.append(Input(name, (f"gbuffer.{name}",), optional=name in EXTENDED,
                           description=f"G-buffer {name.replace('_', ' ')}"))
    return ports


def extended_defines(context) -> dict[str, object]:
    """EXTENDED_GBUFFER for shaders/common/gbuffer_inputs.glsl when the targets are wired."""
    return {"EXTENDED_GBUFFER": 1} if context.input("emissive_occlusion") is not None else {}


def bind_extended(program, context) -> None:
    """The extended targets, named as shaders/common/gbuffer_inputs.glsl reads them."""
    for name in EXTENDED:
        texture = context.input(name)
        if texture is not None:
            program.texture(f"u_{name}", texture)


def decode_octahedral(e: np.ndarray) -> np.ndarray:
    """numpy twin of decode_normal()."""
    f = e.astype(np.float32) * np.float32(2.0) - np.float32(1.0)  # 18-bit input: float32 holds it
    n = np.concatenate([f, 1.0 - np.abs(f[..., :1]) - np.abs(f[..., 1:2])], axis=-1)
    t = np.clip(-n[..., 2:3], 0.0, 1.0)
    n[..., :2] += np.where(n[..., :2] >= 0.0, -t, t)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def unpack_normal_material(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """numpy twin of unpack_normal_material(): normals, metallic, material index."""
    p = p.astype(np.uint32)
    lo = p[..., 0] | (p[..., 1] << 16)
    hi = p[..., 2] | (p[..., 3] << 16)
    ux = lo & 0x3FFFF
    uy = (lo >> 18) | ((hi & 0xF) << 14)
    normal = decode_octahedral(np.stack([ux, uy], axis=-1).astype(np.float32) / np.float32(OCT_SCALE))
    metallic = ((hi >> 4) & 0xFFF).astype(np.float32) / np.float32(METALLIC_SCALE)
    return normal, metallic, hi >> 16


def world_positions(depth: np.ndarray, inverse_vp: np.ndarray) -> np.ndarray:
    """World position per pixel (top row first) from reversed-Z window depth (NDC z = depth)."""
    h, w = depth.shape[:2]
    ys, xs = np.mgrid[0:h, 0:w]
    ndc = np.stack([(xs + 0.5) / w * 2 - 1, 1 - (ys + 0.5) / h * 2, depth[..., 0].astype(np.float64),
                    np.ones_like(depth[..., 0])], axis=-1)
    world = ndc @ inverse_vp.T
    return world[..., :3] / world[..., 3:4]


def depth_aovs(context, depth: np.ndarray) -> dict[str, np.ndarray]:
    """``depth`` (camera-space Z) and ``position`` (world P) from a depth texture's pixels;
    0 where empty."""
    cov = (depth[..., 0] > CLEAR_DEPTH)[..., None].astype(np.float32)
    world = world_positions(depth, np.linalg.inv(context.camera.view_projection))
    view = context.camera.view
    z = -(world @ view[2, :3] + view[2, 3])[..., None]
    return {"position": (world * cov).astype(np.float32), "depth": (z * cov).astype(np.float32)}


def depth_aov(name: str, context, texture) -> np.ndarray:
    """One of depth_aovs from a depth texture (the forward pass's)."""
    return depth_aovs(context, context.read(texture))[name]


DEPTH_AOVS = (
    AovSpec("depth", ("Z",), "depth", "float", ("depth", "z", "Z"),
            "camera-space depth (distance along the view axis), 0 where empty"),
    AovSpec("position", ("P.x", "P.y", "P.z"), "data", "float", ("P", "position"),
            "world-space position"),
)


class GBufferPass(RenderPass):
    """Rasterizes the scene once into the G-buffer: reversed-Z float depth, octahedral normal
    with metallic and material index, albedo with roughness, and three extended targets when
    the scene's materials texture inputs the lean ones lack."""

    type_name = "gbuffer"

    class Params(PassParams):
        pass

    def reflect(self, features=None) -> Reflection:
        targets = dict(TARGETS)
        if features is None or features.extended_gbuffer:
            targets.update(EXTENDED)
        outputs = [Output(name, fmt, alias=f"gbuffer.{name}", description=f"G-buffer {name}")
                   for name, fmt in targets.items()]
        return Reflection(outputs=outputs, aovs=[
            *DEPTH_AOVS,
            AovSpec("normal", ("N.x", "N.y", "N.z"), "data", sources=("normal", "N", "Nn"),
                    description="world-space shading normal"),
            AovSpec("albedo", ("R", "G", "B", "A"), "colour",
                    sources=("albedo", "diffuseColor", "basecolor"),
                    description="diffuseColor as the G-buffer holds it, A = coverage"),
            AovSpec("material", ("roughness", "metallic"), "data",
                    description="roughness and metallic as the G-buffer holds them"),
        ])

    def setup(self, context) -> None:
        self.programs = MaterialPrograms("gbuffer.frag")
        colour = [context.output(name) for name in TARGETS if name != "depth"]
        bytes_per_pixel = sum(f.bytes_per_texel for f in TARGETS.values())
        if context.features.extended_gbuffer:
            # these inputs per pixel only for scenes whose materials texture them
            colour += [context.output(name) for name in EXTENDED]
            bytes_per_pixel += sum(f.bytes_per_texel for f in EXTENDED.values())
        self.fbo = context.framebuffer(colour, context.output("depth"))
        context.stats["gbuffer_bytes_per_pixel"] = bytes_per_pixel
        self._cache = None

    def execute(self, context) -> None:
        ctx = context.ctx
        self._cache = None
        self.fbo.use()
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=CLEAR_DEPTH)
        ctx.enable_only(ctx.DEPTH_TEST)
        ctx.depth_func = DEPTH_FUNC
        opaque = context.features.transparent_opaque
        self.programs.draw(context, lambda program: program.set("u_transparent_opaque", opaque),
                           opaque_only=not opaque)
        ctx.disable(ctx.DEPTH_TEST)

    def _decoded(self, context) -> dict:
        """The G-buffer read back and decoded once per frame, for all its AOVs."""
        if self._cache is None:
            depth = context.read(context.output("depth"))
            normal, metallic, _ = unpack_normal_material(context.read(context.output("normal_material")))
            self._cache = {"window_depth": depth, "normal": normal, "metallic": metallic,
                           "cov": (depth[..., 0] > CLEAR_DEPTH)[..., None].astype(np.float32),
                           "ar": context.read(context.output("albedo_roughness"))}
        return self._cache

    def read_aov(self, name: str, context) -> np.ndarray:
        d = self._decoded(context)
        if name in ("depth", "position"):  # both from one reconstruction of the world positions
            if "depth_aovs" not in d:
                d["depth_aovs"] = depth_aovs(context, d["window_depth"])
            return d["depth_aovs"][name]
        cov, ar = d["cov"], d["ar"]
        if name == "normal":
            return (d["normal"] * cov).astype(np.float32)
        if name == "albedo":
            return np.concatenate([ar[..., :3] * cov, cov], axis=-1)
        if name == "material":
            material = np.stack([ar[..., 3], d["metallic"].astype(np.float32)], axis=-1)
            return (material * cov).astype(np.float32)
        raise KeyError(name)
