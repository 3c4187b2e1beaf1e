"""MaterialX surface shaders mapped onto the G-buffer's surface model (UsdPreviewSurface's
inputs). The mappings are written with the same nodes as the pattern graphs, so a constant input
folds to a Material constant and a per-pixel one becomes GLSL; docs/materials.md has the table.

standard_surface follows MaterialX's own translation graph (ND_standard_surface_to_
UsdPreviewSurface in the bxdf/translation library): subsurface mixed into the base colour, the
coat colour tinting what lies under the coat; transmission, which that graph leaves out, lowers
the opacity as Storm's MaterialX path does with transparency on."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

from usdrender.scene.materialx.values import Value, const

Input = Callable[[str], Value]
Op = Callable[..., Value]


@dataclass(frozen=True)
class Field:
    """A UsdPreviewSurface input the mapping yields: its type, its Material field (None: per
    pixel only), and the GLSL assignment to Surface ``s`` (None: constant only)."""

    name: str
    type: str
    material_field: str | None
    statement: str | None
    BY_NAME: ClassVar[dict[str, Field]] = {}

    def assign(self, expr: str) -> str:
        return self.statement.format(expr)

    def python(self, value: Value):
        floats = value.floats()
        if self.type in ("color3", "vector3"):
            return floats[:3]
        if self.type == "integer":
            return bool(int(floats[0]))
        return floats[0]


for _f in (
    Field("diffuseColor", "color3", "diffuse_color", "s.albedo = clamp({}, 0.0, 1.0);"),
    Field("emissiveColor", "color3", "emissive_color", "s.emissive = {} * exposure;"),
    Field("specularColor", "color3", "specular_color", "s.specular = {};"),
    Field("useSpecularWorkflow", "integer", "use_specular_workflow", None),
    # not a UsdPreviewSurface input: specularColor tints the metallic workflow's dielectric lobe
    Field("specularTinted", "integer", "specular_tinted", None),
    Field("metallic", "float", "metallic", "s.metallic = clamp({}, 0.0, 1.0);"),
    Field("roughness", "float", "roughness", "s.roughness = clamp({}, 0.0, 1.0);"),
    Field("clearcoat", "float", "clearcoat", "s.clearcoat = {};"),
    Field("clearcoatRoughness", "float", "clearcoat_roughness", "s.clearcoat_roughness = {};"),
    Field("opacity", "float", "opacity", "s.opacity = {};"),
    Field("opacityThreshold", "float", "opacity_threshold", None),
    Field("ior", "float", "ior", "s.ior = {};"),
    Field("occlusion", "float", "occlusion", "s.occlusion = {};"),
    # a world-space normal (normal maps already applied)
    Field("normal", "vector3", None, "s.normal = normalize({});"),
):
    Field.BY_NAME[_f.name] = _f

ONE3 = const("color3", 1.0)
THIRD = const("vector3", 1.0 / 3.0)


def _specular_weights(inp: Input, op: Op, n: dict[str, str], base: Value, metalness: Value
                      ) -> tuple[Value, dict[str, Value]]:
    """The specular weight w and colour c as UsdPreviewSurface's metallic workflow with a
    tinted dielectric lobe: its F0 and F90 times w c, which is standard_surface's dielectric
    specular (weight times tint times Fresnel) and open_pbr_surface's at w 0 and 1 (it scales
    F0 by w through the IOR, leaving F90 at 1 for any w above 0). open_pbr_surface weights its
    metal lobe by w too: the metallic workflow's metal F0 is the base colour, scaled here by
    mix(1, w, metalness), exact for metalness 0 and 1. Returns the base colour and the fields."""
    weight = inp(n["specular"])
    tint = op("multiply", "color3", in1=inp("specular_color"), in2=weight)
    if n["weights_metal"]:
        base = op("multiply", "color3", in1=base,
                  in2=op("mix", "float", fg=weight, bg=const("float", 1.0), mix=metalness))
    return base, {"specularColor": tint, "specularTinted": const("integer", 1)}


def _world_normal(value: Value) -> dict[str, Value]:
    """A connected world-space normal input; the unconnected default (Nworld) is the
    geometry's own normal, which needs no code."""
    return {"normal": value} if value.dynamic and value.expr != "N" else {}


def _layered(inp: Input, op: Op, n: dict[str, str]) -> dict[str, Value]:
    """standard_surface and open_pbr_surface share one layering; ``n`` names their inputs."""
    coat = inp(n["coat"])
    coat_tint = op("mix", "color3", fg=inp("coat_color"), bg=ONE3, mix=coat)
    metalness = inp(n["metalness"])
    base = op("multiply", "color3", in1=inp("base_color"), in2=inp(n["base"]))
    base, specular = _specular_weights(inp, op, n, base, metalness)
    base = op("mix", "color3", fg=inp("subsurface_color"), bg=base, mix=inp(n["subsurface"]))
    emission = op("multiply", "color3", in1=inp("emission_color"), in2=inp(n["emission"]))
    opacity = inp(n["opacity"])
    if opacity.type == "color3":  # standard_surface: the mean of a colour opacity
        opacity = op("dotproduct", "float", in1=op("convert", "vector3", **{"in": opacity}), in2=THIRD)
    opacity = op("multiply", "float", in1=opacity,
                 in2=op("subtract", "float", in1=const("float", 1.0), in2=inp(n["transmission"])))
    clearcoat = op("dotproduct", "float", in1=op("convert", "vector3", **{
        "in": op("multiply", "color3", in1=inp("coat_color"), in2=coat)}), in2=THIRD) \
        if n["coat_tints_clearcoat"] else coat
    return {
        "diffuseColor": op("multiply", "color3", in1=base, in2=coat_tint),
        "metallic": metalness,
        "roughness": inp("specular_roughness"),
        "ior": inp(n["ior"]),
        "clearcoat": clearcoat,
        "clearcoatRoughness": inp("coat_roughness"),
        "emissiveColor": op("multiply", "color3", in1=emission, in2=coat_tint),
        "opacity": opacity,
        **_world_normal(inp(n["normal"])),
        **specular,
    }


def standard_surface(inp: Input, op: Op) -> dict[str, Value]:
    return _layered(inp, op, {"coat": "coat", "base": "base", "subsurface": "subsurface",
                              "emission": "emission", "opacity": "opacity",
                              "transmission": "transmission", "metalness": "metalness",
                              "ior": "specular_IOR", "normal": "normal", "specular": "specular",
                              "coat_tints_clearcoat": True, "weights_metal": False})


def open_pbr_surface(inp: Input, op: Op) -> dict[str, Value]:
    return _layered(inp, op, {"coat": "coat_weight", "base": "base_weight",
                              "subsurface": "subsurface_weight", "emission": "emission_luminance",
                              "opacity": "geometry_opacity", "transmission": "transmission_weight",
                              "metalness": "base_metalness", "ior": "specular_ior",
                              "normal": "geometry_normal", "specular": "specular_weight",
                              "coat_tints_clearcoat": False, "weights_metal": True})


def gltf_pbr(inp: Input, op: Op) -> dict[str, Value]:
    """alpha_mode 0 opaque, 1 mask (a cutout at alpha_cutoff), 2 blend."""
    mode = inp("alpha_mode")
    mode = int(mode.const) if not mode.dynamic else 2
    opacity = const("float", 1.0) if mode == 0 else inp("alpha")
    opacity = op("multiply", "float", in1=opacity,
                 in2=op("subtract", "float", in1=const("float", 1.0), in2=inp("transmission")))
    out = {
        "diffuseColor": inp("base_color"),
        "metallic": inp("metallic"),
        "roughness": inp("roughness"),
        "ior": inp("ior"),
        "occlusion": inp("occlusion"),
        "clearcoat": inp("clearcoat"),
        "clearcoatRoughness": inp("clearcoat_roughness"),
        "emissiveColor": op("multiply", "color3", in1=inp("emissive"), in2=inp("emissive_strength")),
        "opacity": opacity,
        **_world_normal(inp("normal")),
    }
    if mode == 1:
        out["opacityThreshold"] = inp("alpha_cutoff")
    return out


def usd_preview_surface(inp: Input, op: Op) -> dict[str, Value]:
    """MaterialX's UsdPreviewSurface: the inputs as they are; its normal is in tangent space."""
    names = ("diffuseColor", "emissiveColor", "useSpecularWorkflow", "specularColor", "metallic",
             "roughness", "clearcoat", "clearcoatRoughness", "opacity", "opacityThreshold", "ior",
             "occlusion")
    out = {name: inp(name) for name in names}
    normal = inp("normal")
    if normal.dynamic:
        out["normal"] = Value("vector3", expr=f"perturb_normal(P, N, st, {normal.expr})")
    return out


SURFACES = {
    "ND_standard_surface_surfaceshader": standard_surface,
    "ND_open_pbr_surface_surfaceshader": open_pbr_surface,
    "ND_gltf_pbr_surfaceshader": gltf_pbr,
    "ND_UsdPreviewSurface_surfaceshader": usd_preview_surface,
}
