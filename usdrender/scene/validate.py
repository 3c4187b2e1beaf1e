"""Non-finite and degenerate values in a stage, found before they reach the GPU (where they
become black or NaN pixels, or a division by zero in a projection matrix).

- a camera that cannot make an image is an error naming the camera and the attribute;
- a mesh whose transform is not finite is skipped, one scaled to zero (a singular transform)
  is not drawn, an implicit prim with a size that is not a positive finite number is skipped,
  and a non-finite material value falls back to its spec default: each with a warning about
  bad input, so --strict makes it exit 2.

Values are judged as float32, what the GPU receives: 1e39 is finite in the stage's doubles but
infinite on the GPU."""

from __future__ import annotations

import dataclasses

import numpy as np

from usdrender import log
from usdrender.errors import InputError
from usdrender.scene.types import Camera, Material

FRAMED = "<framed>"


def _finite32(value) -> bool:
    with np.errstate(over="ignore", invalid="ignore"):
        return bool(np.isfinite(np.asarray(value, dtype=np.float64).astype(np.float32)).all())


def check_camera(cam: Camera) -> None:
    """Raise InputError for the first attribute of ``cam`` that cannot make an image."""
    def bad(attr: str, why: str, value=None) -> InputError:
        got = "" if value is None else f" (got {value!r})"
        if cam.path == FRAMED:
            return InputError(f"the stage's bounds are too large or not finite, so no camera can "
                              f"frame them ({attr}: {why}{got}); give the stage a camera")
        return InputError(f"{cam.path}.{attr}: {why}{got}")

    world = np.asarray(cam.world, dtype=np.float64)
    if not _finite32(world):
        raise bad("xformOp:*", "its world transform has NaN or infinite (beyond float) values")
    if abs(np.linalg.det(world[:3, :3])) < 1e-30:
        raise bad("xformOp:*", "its world transform is singular (a scale of 0?)")
    perspective = cam.projection != "orthographic"
    checks = [("horizontalAperture", cam.horizontal_aperture, True),
              ("verticalAperture", cam.vertical_aperture, True),
              ("horizontalApertureOffset", cam.horizontal_aperture_offset, False),
              ("verticalApertureOffset", cam.vertical_aperture_offset, False),
              ("focalLength", cam.focal_length, perspective)]
    for attr, value, positive in checks:
        if not _finite32(value) or (positive and not value > 0.0):
            raise bad(attr, "must be a positive, finite number" if positive else "is not finite", value)
    near, far = cam.near, cam.far
    if not (_finite32(near) and _finite32(far)):
        raise bad("clippingRange", "must be finite", (near, far))
    if perspective and not near > 0.0:
        raise bad("clippingRange", "near must be greater than 0 for a perspective camera", (near, far))
    if not near < far:
        raise bad("clippingRange", "near must be less than far", (near, far))
    if not _finite32(cam.exposure_scale) or cam.exposure_scale < 0.0:
        raise bad("exposure", "exposure, exposure:iso, :time, :fStop and :responsivity give a "
                  "scale that is not a non-negative, finite number", cam.exposure_scale)
    for plane in cam.clipping_planes:
        if not _finite32(plane):
            raise bad("clippingPlanes", "each plane must be finite", plane)


# A 3 x 3 whose volume, relative to the product of its axes' lengths, is below float32's
# precision has a zero (or lost) axis: a prim scaled to zero, which animators do to hide it.
SINGULAR_RATIO = 2.0 ** -23


def singular_rows(matrices: np.ndarray) -> np.ndarray:
    """Which (N, 4, 4) row-vector transforms have a singular 3 x 3 part, judged by the
    determinant against the axes' lengths (Hadamard's bound), so no matrix is inverted."""
    m = np.asarray(matrices, dtype=np.float64)
    # the cofactor expansion by components, as lights._singular does for one light: batched
    # np.linalg.det and norm cost several times more on a PointInstancer's 100,000 rows
    (a, b, c), (d, e, f), (g, h, i) = [[m[:, r, k] for k in range(3)] for r in range(3)]
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        volume = np.abs(a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g))
        axes = np.sqrt(a * a + b * b + c * c) * np.sqrt(d * d + e * e + f * f) * \
            np.sqrt(g * g + h * h + i * i)
        ratio = volume / axes
    return ~(ratio >= SINGULAR_RATIO)  # NaN (a zero axis: 0 / 0) is singular too


def checked_instances(groups: list[np.ndarray]
                      ) -> tuple[list[tuple[np.ndarray, np.ndarray] | None], np.ndarray]:
    """Per (N, 4, 4) array of instance transforms: which rows are finite (as float32) and which
    of those are singular (None for an array whose every row is finite and not singular: drawn
    as it is, finite_instances has nothing to say of it), and whether each array is so, for all
    the arrays in one pass (a scene of thousands of meshes of one instance each spent most of
    its validation in per-mesh numpy calls)."""
    if not groups:
        return [], np.zeros(0, dtype=bool)
    rows = np.concatenate(groups)
    with np.errstate(over="ignore", invalid="ignore"):
        ok = np.isfinite(rows.astype(np.float32)).reshape(len(rows), -1).all(axis=1)
    singular = ok & singular_rows(rows if ok.all() else np.where(ok[:, None, None], rows, np.eye(4)))
    bounds = np.concatenate([[0], np.cumsum([len(g) for g in groups])])
    # the bad rows before each array's start and end (an empty array has none)
    bad_before = np.concatenate([[0], np.cumsum(~ok | singular)])
    clean = bad_before[bounds[1:]] == bad_before[bounds[:-1]]
    checks: list[tuple[np.ndarray, np.ndarray] | None] = [None] * len(groups)
    for i in np.flatnonzero(~clean).tolist():  # the few arrays with something to say
        checks[i] = ok[bounds[i]:bounds[i + 1]], singular[bounds[i]:bounds[i + 1]]
    return checks, clean


def finite_instances(path: str, instances: np.ndarray,
                     flags: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray | None:
    """Which instance transforms of a mesh can be drawn, as a row mask: finite (as float32)
    and not singular (a scale of 0), each problem warned about; None when none is finite, all
    False when the rest are singular (the mesh is hidden, not broken). The singular messages
    hold no counts, so a frame range meeting them in every frame warns once. ``flags``: the
    rows' checked_instances, where the caller computed them for many meshes at once."""
    if flags is None:
        flags = checked_instances([instances])[0][0]
        if flags is None:  # every row finite and not singular
            return np.ones(len(instances), dtype=bool)
    ok, singular = flags
    ok = ok.copy()
    if not ok.all():
        if not ok.any():
            log.warn(f"{path}: its transform is not finite (NaN, infinite or beyond float range); "
                     "mesh skipped", True)
            return None
        log.warn(f"{path}: {int((~ok).sum())} of {len(ok)} instance transforms are not finite; "
                 "those instances skipped", True)
    if singular.any():
        if singular.sum() == ok.sum():
            log.warn(f"{path}: its transform is singular (scaled to 0 on some axis); not drawn", True)
            return np.zeros(len(ok), dtype=bool)
        log.warn(f"{path}: instances whose transform is singular (scaled to 0 on some axis) are "
                 "not drawn", True)
        ok &= ~singular
    return ok


def positive_size(prim_path: str, attr: str, value: float, allow_zero: bool = False) -> bool:
    """An implicit prim's radius, size, width or length (height: ``allow_zero``) is usable;
    otherwise warn (the prim is skipped)."""
    if _finite32(value) and (value >= 0.0 if allow_zero else value > 0.0):
        return True
    need = "non-negative" if allow_zero else "positive"
    log.warn(f"{prim_path}.{attr}: {value!r} is not a {need}, finite number; prim skipped", True)
    return False


_DEFAULTS = {f.name: f.default for f in dataclasses.fields(Material)
             if f.default is not dataclasses.MISSING}
_TEXTURE_FIELDS = ("scale", "bias", "fallback", "uv_transform")


def finite_material_values(path: str, values: dict, textures: dict) -> tuple[dict, dict]:
    """``values`` (Material field -> constant) and ``textures`` (input -> TextureRef) with every
    non-finite number replaced by its UsdPreviewSurface default, warned about once per material."""
    fields = [name for name, value in values.items()
              if not isinstance(value, bool) and name in _DEFAULTS and not _finite32(value)]
    fixed = {**values, **{name: _DEFAULTS[name] for name in fields}}
    bad = [_input_name(name) for name in fields]
    refs = dict(textures)
    for name, ref in textures.items():
        broken = [f for f in _TEXTURE_FIELDS if not _finite32(getattr(ref, f))]
        if broken:
            defaults = {f.name: f.default for f in dataclasses.fields(ref)}
            refs[name] = dataclasses.replace(ref, **{f: defaults[f] for f in broken})
            bad += [f"{name} texture {f}" for f in broken]
    if bad:
        log.warn(f"{path}: {', '.join(bad)} not finite (NaN, infinite or beyond float range); "
                 "the UsdPreviewSurface default is used", True)
    return fixed, refs


def _input_name(field: str) -> str:
    """UsdPreviewSurface's name of a Material field (emissive_color -> emissiveColor)."""
    head, *rest = field.split("_")
    return head + "".join(part.title() for part in rest)
