"""Material textures on the GPU: each texture file uploaded once (mipmapped, sRGB decoded by
the hardware where the file is sRGB), bound per material before that material's draws."""

from __future__ import annotations

import moderngl
import numpy as np

from usdrender.gpu.material_graphs import PARAM_VEC4, graph_params
from usdrender.gpu.material_variants import MaterialVariant, material_variant
from usdrender.scene.materials import TEXTURED_INPUTS
from usdrender.scene.texture_colour import LINEAR, SRGB
from usdrender.scene.texture_files import TextureFiles
from usdrender.scene.textures import TextureRef
from usdrender.scene.types import Scene

UDIM_TILES = 100  # 1001-1100
EMISSIVE_SLOT = TEXTURED_INPUTS.index("emissiveColor")
# inputs whose textures are colours (a tagged colour space applies); the others are data
COLOUR_INPUTS = ("diffuseColor", "emissiveColor", "specularColor")
GL_SRGB8 = 0x8C41
GL_SRGB8_ALPHA8 = 0x8C43
_SWIZZLE = {1: "RRR1", 2: "RRRG", 3: "RGB1", 4: "RGBA"}
# "graph": a MaterialX image, read by the graph's code (textured() stays false for its slot)
_CHANNEL = {"r": 0, "g": 1, "b": 2, "a": 3, "rgb": 4, "graph": -1}
_NO_PARAMS = [(0.0, 0.0, 0.0, 0.0)] * PARAM_VEC4
_WRAP = {"black": 0, "clamp": 1, "repeat": 2, "mirror": 3}
_FILE_WRAP = {"black": "black", "clamp": "clamp", "periodic": "repeat", "mirror": "mirror"}


def wrap_mode(mode: str, from_file: str | None) -> int:
    if mode == "useMetadata":
        return _WRAP[_FILE_WRAP.get(from_file or "", "black")]
    return _WRAP.get(mode, _WRAP["black"])


class MaterialTextures:
    def __init__(self, ctx: moderngl.Context, files: TextureFiles | None):
        self.ctx = ctx
        self.files = files
        self._textures: dict[tuple, moderngl.Texture | moderngl.TextureArray] = {}
        self._udim_layers: dict[tuple, list[int]] = {}
        self._samplers: dict[tuple[int, int], moderngl.Sampler] = {}
        self.bindings: dict[int, list[tuple[int, TextureRef, tuple[int, int], bool]]] = {}
        self.params: dict[int, list] = {}  # material -> its MaterialX graph parameters
        self.exposure = 1.0
        self.colour_key = None  # the texture colour conversion prepare() used
        # 1 x 1 2D and array textures for the slots a material leaves untextured (_bind_blanks)
        self._blanks: tuple | None = (ctx.texture((1, 1), 4, bytes(4)),
                                      ctx.texture_array((1, 1, 1), 4, bytes(4)))

    def stale(self) -> bool:
        """Whether the working space changed since prepare(): textures decode again."""
        return self.files is not None and self.files.colour.key != self.colour_key

    def prepare(self, scene: Scene) -> None:
        """Upload what the scene's materials need (textures already uploaded are kept)."""
        self.bindings = {}
        self.params = {}
        self.colour_key = self.files.colour.key if self.files else None
        self.exposure = scene.camera.exposure_scale  # textured emission is scaled like lights
        for index, material in enumerate(scene.materials):
            slots = []
            # UsdPreviewSurface textures by input; a MaterialX graph's images by slot
            textures = [(TEXTURED_INPUTS.index(name), ref, name in COLOUR_INPUTS)
                        for name, ref in material.textures.items()]
            if material.graph is not None:
                textures += list(zip(range(len(material.graph.images)), material.graph.images,
                                     material.graph.image_colour, strict=True))
            for slot, ref, colour in textures:
                image = self.files.get(ref.file) if self.files else "no texture cache"
                if isinstance(image, str):
                    continue  # the scene layer warned and used the fallback already
                # texture colour spaces: linear, the hardware's sRGB decode, or OCIO on the CPU
                decode = self.files.colour.decode(ref.color_space, image.eight_bit, image.channels,
                                                  colour=colour)
                if decode not in (LINEAR, SRGB):
                    image = self.files.converted(ref.file, decode)
                srgb = decode == SRGB
                # an OCIO conversion depends on the working space too
                key = (ref.file, decode, None if decode in (LINEAR, SRGB) else self.colour_key)
                if key not in self._textures:
                    self._textures[key] = self._upload_udim(image, srgb, key) if image.tiles \
                        else self._upload(image, srgb)
                wraps = (wrap_mode(ref.wrap_s, image.wrap[0]), wrap_mode(ref.wrap_t, image.wrap[1]))
                slots.append((slot, ref, wraps, srgb, key))
            if slots:
                self.bindings[index] = slots
            if material.graph is not None:
                self.params[index] = graph_params(material)

    def variant(self, material: int, graph: int) -> MaterialVariant:
        """The program variant of material ``material`` (its MaterialX graph case ``graph``):
        the slots prepare() bound it, not the ones it names, so a file that failed to load
        leaves its input constant as the uniforms did."""
        bound = self.bindings.get(material, [])
        return material_variant([slot for slot, ref, *_ in bound if ref.channel != "graph"],
                                [slot for slot, *_, key in bound if key in self._udim_layers], graph)

    def _upload(self, image, srgb: bool) -> moderngl.Texture:
        h, w, c = image.pixels.shape
        data = np.ascontiguousarray(image.pixels[::-1])  # GL's first row is st.y = 0
        if image.eight_bit:
            internal = None
            if srgb and c >= 3:
                data = data[..., :4]
                internal = GL_SRGB8_ALPHA8 if c == 4 else GL_SRGB8
            tex = self.ctx.texture((w, h), c, data.tobytes(), dtype="f1", internal_format=internal)
        else:
            if srgb:  # sRGB-encoded float data is rare; decode on the CPU
                rgb = data[..., :3]
                data = data.copy()
                data[..., :3] = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
            tex = self.ctx.texture((w, h), c, data.astype(np.float32).tobytes(), dtype="f4")
        tex.swizzle = _SWIZZLE[c]
        tex.build_mipmaps()
        return tex

    def _upload_udim(self, image, srgb: bool, key) -> moderngl.TextureArray:
        """A UDIM set as a texture array (sRGB decoded on the CPU: arrays take no sRGB format)."""
        layers, h, w, c = image.pixels.shape
        data = image.pixels[:, ::-1].copy()
        if srgb:
            rgb = data[..., :3]
            data[..., :3] = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
        tex = self.ctx.texture_array((w, h, layers), c, data.astype(np.float16).tobytes(), dtype="f2")
        tex.swizzle = _SWIZZLE[c]
        tex.build_mipmaps()
        tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        tex.anisotropy = 16.0
        lookup = [-1] * UDIM_TILES
        for layer, tile in enumerate(image.tiles):
            lookup[tile - 1001] = layer
        self._udim_layers[key] = lookup
        return tex

    def _sampler(self, wraps: tuple[int, int]) -> moderngl.Sampler:
        if wraps not in self._samplers:
            sampler = self.ctx.sampler(
                repeat_x=wraps[0] == _WRAP["repeat"], repeat_y=wraps[1] == _WRAP["repeat"],
                filter=(moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR), anisotropy=16.0)
            self._samplers[wraps] = sampler
        return self._samplers[wraps]

    def bind(self, program, material: int) -> None:
        """Uniforms and textures for one material's draws (-1 channel = untextured); units
        come from the program's binder (usdrender.gpu.binder.Program)."""
        n = len(TEXTURED_INPUTS)
        channels, scales, biases = [-1] * n, [(1.0,) * 4] * n, [(0.0,) * 4] * n
        row0, row1, wrap = [(1.0, 0.0, 0.0)] * n, [(0.0, 1.0, 0.0)] * n, [(2, 2)] * n
        udim, layers = [0] * n, [-1] * (n * UDIM_TILES)
        bound = self.bindings.get(material, [])
        self._bind_blanks(program, {slot for slot, *_ in bound})
        for slot, ref, wraps, _srgb, key in bound:
            if key in self._udim_layers:
                program.texture("u_tex_udim", self._textures[key], index=slot)
                udim[slot] = 1
                layers[slot * UDIM_TILES:(slot + 1) * UDIM_TILES] = self._udim_layers[key]
            else:
                program.texture("u_tex", self._textures[key], index=slot, sampler=self._sampler(wraps))
            channels[slot] = _CHANNEL[ref.channel]
            scales[slot], biases[slot] = ref.scale, ref.bias
            if slot == EMISSIVE_SLOT and ref.channel != "graph":  # graphs expose in GLSL
                k = self.exposure
                scales[slot] = (*(c * k for c in ref.scale[:3]), ref.scale[3])
                biases[slot] = (*(c * k for c in ref.bias[:3]), ref.bias[3])
            m = ref.transform_matrix()
            row0[slot], row1[slot] = tuple(m[0]), tuple(m[1])
            wrap[slot] = wraps
        for name, value in (("u_tex_is_udim", udim), ("u_udim_layer", layers),
                            ("u_tex_channel", channels), ("u_tex_scale", scales),
                            ("u_tex_bias", biases), ("u_tex_row0", row0), ("u_tex_row1", row1),
                            ("u_tex_wrap", wrap),
                            ("u_graph_param", self.params.get(material, _NO_PARAMS))):
            if name in program:
                member = program[name]
                # the compiler may keep only the leading elements an array shader uses
                member.value = value[: member.array_length] if member.array_length > 1 else value[0]

    def _bind_blanks(self, program, used: set[int]) -> None:
        """A 1 x 1 texture on the units of the slots the material leaves untextured. Whatever an
        earlier pass left bound there (a render target, a large mipmapped map) would otherwise
        be what those samplers see, and llvmpipe pays for sampling it even in untaken branches:
        the G-buffer pass ran 3 to 5 times slower with the passes' targets on those units."""
        if self._blanks is None:  # released
            return
        for slot in range(len(TEXTURED_INPUTS)):
            if slot not in used:
                program.texture("u_tex", self._blanks[0], index=slot)
                program.texture("u_tex_udim", self._blanks[1], index=slot)

    def release(self) -> None:
        if self._blanks is not None:
            for blank in self._blanks:
                blank.release()
            self._blanks = None
        for tex in self._textures.values():
            tex.release()
        for sampler in self._samplers.values():
            sampler.release()
