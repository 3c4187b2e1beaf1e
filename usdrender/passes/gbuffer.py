"""Geometry pass: rasterizes the scene once into a lean G-buffer (multiple render targets)."""

from __future__ import annotations

import moderngl
import numpy as np

from usdrender.gpu.depth import CLEAR_DEPTH, DEPTH_FUNC
from usdrender.gpu.shaders import program
from usdrender.passes.base import (
    Aov,
    Frame,
    PassParams,
    RenderPass,
    ResourceDesc,
    draw_scene,
    read_texture,
    set_uniform,
)

# See shaders/common/gbuffer.glsl for the packing; the numpy twins below decode it.
TARGETS = (
    ResourceDesc("gbuffer.depth", 1, "f4", depth=True),
    ResourceDesc("gbuffer.normal_material", 4, "u2"),
    ResourceDesc("gbuffer.albedo_roughness", 4, "nu2"),
)
# Added only when a material textures an input the two lean targets lack, or reads it from a
# primvar (needs_extended).
EXTENDED = (ResourceDesc("gbuffer.emissive_occlusion", 4, "f2"),
            ResourceDesc("gbuffer.specular_ior", 4, "f2"),
            ResourceDesc("gbuffer.clearcoat", 2, "f2"))
EXTENDED_UNIFORMS = ("u_emissive_occlusion", "u_specular_ior", "u_clearcoat")
OCT_SCALE = 2**18 - 1


def bind_extended(prog: moderngl.Program, frame: Frame, first_unit: int) -> None:
    """The extended targets (when the G-buffer has them) on texture units from ``first_unit``,
    named as shaders/common/gbuffer_inputs.glsl reads them."""
    if EXTENDED[0].name not in frame.textures:
        return
    for i, (desc, uniform) in enumerate(zip(EXTENDED, EXTENDED_UNIFORMS, strict=True)):
        frame.textures[desc.name].use(first_unit + i)
        set_uniform(prog, uniform, first_unit + i)


def needs_extended(scene) -> bool:
    from usdrender.scene.materials import EXTENDED_INPUTS

    return any(m.per_pixel(name) for m in scene.materials for name in EXTENDED_INPUTS)
METALLIC_SCALE = 2**12 - 1


def decode_octahedral(e: np.ndarray) -> np.ndarray:
    """numpy twin of decode_normal()."""
    f = e.astype(np.float64) * 2.0 - 1.0
    n = np.concatenate([f, 1.0 - np.abs(f[..., :1]) - np.abs(f[..., 1:2])], axis=-1)
    t = np.clip(-n[..., 2:3], 0.0, 1.0)
    n[..., :2] += np.where(n[..., :2] >= 0.0, -t, t)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def unpack_normal_material(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """numpy twin of unpack_normal_material(): normals, metallic, material index."""
    p = p.astype(np.uint64)
    lo = p[..., 0] | (p[..., 1] << 16)
    hi = p[..., 2] | (p[..., 3] << 16)
    ux = lo & 0x3FFFF
    uy = (lo >> 18) | ((hi & 0xF) << 14)
    normal = decode_octahedral(np.stack([ux, uy], axis=-1) / OCT_SCALE)
    metallic = ((hi >> 4) & 0xFFF) / METALLIC_SCALE
    return normal, metallic, hi >> 16


def world_positions(depth: np.ndarray, inverse_vp: np.ndarray) -> np.ndarray:
    """World position per pixel (top row first) from reversed-Z window depth (NDC z = depth)."""
    h, w = depth.shape[:2]
    ys, xs = np.mgrid[0:h, 0:w]
    ndc = np.stack([(xs + 0.5) / w * 2 - 1, 1 - (ys + 0.5) / h * 2, depth[..., 0].astype(np.float64),
                    np.ones_like(depth[..., 0])], axis=-1)
    world = ndc @ inverse_vp.T
    return world[..., :3] / world[..., 3:4]


def depth_aov(name: str, frame: Frame, texture: str) -> Aov:
    """``depth`` (camera-space Z) or ``position`` (world P) from a depth texture; 0 where empty."""
    depth = read_texture(frame.textures[texture])
    cov = (depth[..., 0] > CLEAR_DEPTH)[..., None].astype(np.float32)
    world = world_positions(depth, np.linalg.inv(frame.camera.view_projection))
    if name == "position":
        return Aov(name, (world * cov).astype(np.float32), ("P.x", "P.y", "P.z"), "float")
    homog = np.concatenate([world, np.ones_like(world[..., :1])], axis=-1)
    z = -(homog @ frame.camera.view.T)[..., 2:3]
    return Aov(name, (z * cov).astype(np.float32), ("Z",), "float")


class GBufferPass(RenderPass):
    type_name = "gbuffer"

    class Params(PassParams):
        pass

    def outputs(self) -> list[ResourceDesc]:
        return list(TARGETS)

    def aovs(self) -> dict[str, str]:
        return {
            "depth": "Z: camera-space depth (distance along the view axis), float",
            "position": "P.x P.y P.z: world-space position, float",
            "normal": "N.x N.y N.z: world-space shading normal",
            "albedo": "R G B A: diffuseColor as stored in the G-buffer, A = coverage",
            "material": "roughness metallic: as stored in the G-buffer",
        }

    def setup(self, frame: Frame) -> None:
        from usdrender.graph import allocate

        self.program = program(frame.ctx, "geometry.vert", "gbuffer.frag",
                               includes=frame.scene.shader_includes)
        self.vao = frame.scene.vertex_array(self.program)
        t = frame.textures
        colour = [t[d.name] for d in TARGETS[1:]]
        bytes_per_pixel = sum(d.bytes_per_pixel for d in TARGETS)
        if needs_extended(frame.scene.scene):
            # these inputs per pixel only for scenes whose materials texture them
            for desc in EXTENDED:
                if desc.name not in t:
                    t[desc.name] = allocate(frame.ctx, desc, frame.size)
                colour.append(t[desc.name])
                bytes_per_pixel += desc.bytes_per_pixel
        self.fbo = frame.ctx.framebuffer(color_attachments=colour,
                                         depth_attachment=t["gbuffer.depth"])
        frame.stats["gbuffer_bytes_per_pixel"] = bytes_per_pixel

    def execute(self, frame: Frame) -> None:
        ctx = frame.ctx
        self.fbo.use()
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=CLEAR_DEPTH)
        ctx.enable_only(moderngl.DEPTH_TEST)
        ctx.depth_func = DEPTH_FUNC
        set_uniform(self.program, "u_transparent_opaque", frame.scene.transparent_opaque)
        draw_scene(frame, self.vao)
        ctx.disable(moderngl.DEPTH_TEST)

    def read_aov(self, name: str, frame: Frame) -> Aov:
        t = frame.textures
        if name in ("depth", "position"):
            return depth_aov(name, frame, "gbuffer.depth")
        cov = (read_texture(t["gbuffer.depth"])[..., 0] > CLEAR_DEPTH)[..., None].astype(np.float32)
        normal, metallic, _ = unpack_normal_material(read_texture(t["gbuffer.normal_material"]))
        ar = read_texture(t["gbuffer.albedo_roughness"])
        if name == "normal":
            return Aov(name, (normal * cov).astype(np.float32), ("N.x", "N.y", "N.z"))
        if name == "albedo":
            return Aov(name, np.concatenate([ar[..., :3] * cov, cov], axis=-1), ("R", "G", "B", "A"))
        if name == "material":
            pixels = np.stack([ar[..., 3], metallic.astype(np.float32)], axis=-1) * cov
            return Aov(name, pixels.astype(np.float32), ("roughness", "metallic"))
        raise KeyError(name)
