"""What a render will do, decided before any GL work: the stage's RenderSettings and the
request's flags together (flags win), and the checks that need only the pipeline."""

from __future__ import annotations

import os
from dataclasses import dataclass, field

from usdrender import log
from usdrender.errors import InputError, StrictError, listing
from usdrender.framegraph.wiring import resource_bytes
from usdrender.pipeline import Pipeline

# What a pixel costs beyond the pass targets: readback and conversion copies of the AOVs.
READBACK_BYTES_PER_PIXEL = 96


def check_memory(pipeline: Pipeline, width: int, height: int) -> None:
    """Every texture the graph would allocate (internal ones too) and the readback copies, at
    this resolution, against the machine's memory: before any GL work."""
    need = resource_bytes(pipeline.validated_wiring, width, height)
    need += READBACK_BYTES_PER_PIXEL * width * height
    try:
        have = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError):
        return
    if need > have * 0.75:
        raise InputError(f"resolution {width}x{height} needs about {need / 2**30:.1f} GiB, more "
                         f"than this machine can give ({have / 2**30:.1f} GiB)")


def parse_variant(text: str) -> tuple[str, str, str]:
    path, sep, rest = text.partition(":")
    vset, eq, value = rest.partition("=")
    if not (sep and eq and path.startswith("/") and vset and value):
        raise InputError(f"--variant {text}: expected /Prim/Path:variantSet=variant")
    return path, vset, value


def check_settings_prim(stage, wanted: str) -> None:
    """--settings names a RenderSettings prim; else exit 2 listing the ones there are."""
    from pxr import UsdRender

    if UsdRender.Settings(stage.GetPrimAtPath(wanted)):
        return
    found = [str(p.GetPath()) for p in stage.Traverse() if p.IsA(UsdRender.Settings)]
    raise InputError(f"--settings {wanted}: no RenderSettings prim at that path (the stage has "
                     f"{listing(found, 'RenderSettings prim')})")


# warnings whose text is USD's own: no "; what usdrender does instead" clause ends them
_FOREIGN = ("composition: ", "USD ")


def strict_check(strict: bool) -> None:
    """Under --strict a problem in the stage is an error: exit 2 naming the first. Its warning
    ends with what is done instead ("...; its fallback is used"), which --strict does not do:
    that clause moves behind "without --strict"."""
    problems = log.bad_input_warnings()
    if not (strict and problems):
        return
    problem, sep, instead = problems[0].rpartition("; ")
    if not sep or ":" in instead or problems[0].startswith(_FOREIGN):
        problem, instead = problems[0], ""
    more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
    without = f" (without --strict: {instead})" if instead else ""
    raise StrictError(f"--strict: {problem}{more}; the render stopped{without}")


@dataclass
class RenderPlan:
    """What the stage's RenderSettings and the request decide together (flags win)."""

    width: int
    height: int
    camera: str | None
    purposes: tuple[str, ...]
    conform: str
    pixel_aspect: float
    settings: object = None  # RenderSettingsSpec
    products: list = field(default_factory=list)


def settings_resolution(pipeline: Pipeline, settings, explicit: bool) -> tuple[int, int]:
    """The pipeline's resolution (already --res's where ``explicit``), else the RenderSettings'
    where they give one, checked against the machine's memory."""
    from usdrender.pipeline import parse_resolution

    width, height = pipeline.spec.resolution
    if settings and settings.resolution and not explicit:
        try:
            width, height = parse_resolution(list(settings.resolution))
        except ValueError as exc:
            raise InputError(f"{settings.path}.resolution: {exc}") from None
        check_memory(pipeline, width * pipeline.spec.ssaa, height * pipeline.spec.ssaa)
    return width, height


def requested_aovs(pipeline: Pipeline, products: list) -> list[str]:
    """The AOVs a render keeps passes for: the pipeline's, beauty and display, and those the
    RenderProducts' bound vars (render_settings.bind_vars) answer to."""
    from_vars = [var.aov for product in products for var in product.vars if var.aov]
    return list(dict.fromkeys([*pipeline.spec.aovs, "beauty", "display", *from_vars]))


def make_plan(req, pipeline: Pipeline, stage, timecode) -> RenderPlan:
    from usdrender.scene.camera import CONFORM_POLICIES, check_camera
    from usdrender.scene.extract import DEFAULT_PURPOSES
    from usdrender.scene.render_settings import read_render_settings

    if req.settings:
        check_settings_prim(stage, req.settings)
    settings = read_render_settings(stage, req.settings, timecode)
    width, height = settings_resolution(pipeline, settings, req.resolution is not None)
    conform = req.conform or (settings.conform if settings else "expandAperture")
    if conform not in CONFORM_POLICIES:
        raise InputError(f"{settings.path}.aspectRatioConformPolicy: {conform!r} is not one of "
                         f"{', '.join(CONFORM_POLICIES)}")
    camera = req.camera or (settings.camera if settings else None)
    if camera:  # before extraction: the message says where the name came from
        check_camera(stage, camera, "--camera" if req.camera else f"{settings.path}.camera")
    return RenderPlan(
        width, height,
        camera=camera,
        purposes=req.purposes or (settings.purposes if settings and settings.purposes
                                  else DEFAULT_PURPOSES),
        conform=conform,
        pixel_aspect=settings.pixel_aspect if settings else 1.0,
        settings=settings,
        products=settings.products if settings else [],
    )
