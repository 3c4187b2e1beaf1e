"""Which surfaces are transparent: the G-buffer skips them, the transparent pass draws them
back to front, and shadow maps leave them out, all by the same test."""

from __future__ import annotations

import numpy as np


def is_transparent(material) -> bool:
    """Python twin of is_transparent() in shaders/common/opacity.glsl."""
    return material.opacity_threshold <= 0.0 and (material.opacity < 1.0 or
                                                  material.per_pixel("opacity"))


def transparent_prims(scene) -> list[str]:
    """Paths of the meshes with a transparent material on any of their faces."""
    return [m.path for m in scene.meshes
            if any(is_transparent(scene.materials[g.material]) for g in m.groups)]


def transparent_commands(scene, owners: list[tuple[int, int]]) -> list[int]:
    """Draw commands (mesh groups, ``owners``: (mesh, group) per command) with a transparent
    material."""
    return [c for c, (mesh, group) in enumerate(owners)
            if is_transparent(scene.materials[scene.meshes[mesh].groups[group].material])]


def back_to_front(scene, commands: list[int], owners: list[tuple[int, int]],
                  view: np.ndarray) -> list[int]:
    """Commands ordered by the view depth of their mesh's bounding-box centre (averaged over
    its instances), farthest first (camera space looks down -z)."""
    depths = []
    for c in commands:
        mesh = scene.meshes[owners[c][0]]
        lo, hi = mesh.positions.min(axis=0), mesh.positions.max(axis=0)
        centre = np.append((lo + hi) / 2.0, 1.0) @ mesh.instances  # (N, 4)
        depths.append(float((centre @ view.T)[:, 2].mean()))
    return [commands[k] for k in np.argsort(depths, kind="stable")]
