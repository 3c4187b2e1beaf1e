"""Material program variants: what a material asks of the programs that draw it, decided at
compile time. Materials that texture the same inputs (UDIM sets alike) and share a MaterialX
graph shape (or have none) share one variant, whatever their constants, files, transforms or
wrap modes: those stay uniforms. A pass compiles one program per variant its frame draws, so a
constant material's program holds no texture branch and no sampler, and a stage of 20 materials
compiles a handful of programs (docs/materials.md#program-variants)."""

from __future__ import annotations

from dataclasses import dataclass

from usdrender.scene.materials import TEXTURED_INPUTS


@dataclass(frozen=True, order=True)
class MaterialVariant:
    """``textured``, ``udim``: bit i set for TEXTURED_INPUTS[i] (a MaterialX graph's image
    slot i for ``udim``) read from a texture, a UDIM set; ``graph``: the GraphRegistry case of
    its MaterialX graph, -1 for none."""

    textured: int = 0
    udim: int = 0
    graph: int = -1

    def defines(self) -> dict[str, object]:
        """What shaders/common/surface.glsl compiles the variant from."""
        return {"MATERIAL_VARIANT": 1, "MATERIAL_TEXTURED": f"0x{self.textured:x}",
                "MATERIAL_UDIM": f"0x{self.udim:x}", "MATERIAL_GRAPH": self.graph}

    @property
    def label(self) -> str:
        """For logs and benchmarks: the textured inputs and the graph case."""
        inputs = [name for i, name in enumerate(TEXTURED_INPUTS) if self.textured >> i & 1]
        parts = ["+".join(inputs) if inputs else "constant"]
        if self.graph >= 0:
            parts.append(f"graph {self.graph}")
        if self.udim:
            parts.append(f"udim 0x{self.udim:x}")
        return ", ".join(parts)


CONSTANT = MaterialVariant()


def material_variant(slots, udim_slots, graph: int) -> MaterialVariant:
    """The variant of one material from the texture slots its draws bind: ``slots`` the
    UsdPreviewSurface inputs read from a texture (MaterialX images excluded: the graph's code
    reads them), ``udim_slots`` every bound slot holding a UDIM set."""
    return MaterialVariant(sum(1 << s for s in set(slots)), sum(1 << s for s in set(udim_slots)),
                           graph)


OPACITY_BIT = 1 << TEXTURED_INPUTS.index("opacity")


def shader_transparent(material, variant: MaterialVariant) -> bool:
    """Python twin of is_transparent() in shaders/common/opacity.glsl for a material drawn with
    ``variant``: its opacity is textured only where a texture is bound (scene/transparency.py
    asks the scene, which counts a file that failed to load)."""
    connected = bool(variant.textured & OPACITY_BIT) or "opacity" in material.a_inputs or (
        material.graph is not None and "opacity" in material.graph.fields)
    return material.opacity_threshold <= 0.0 and (material.opacity < 1.0 or connected)
