"""OpenColorIO set-up: the config ($OCIO, else the built-in default), display, view and the
scene-linear working space the renderer shades in."""

from __future__ import annotations

import os

import numpy as np
import PyOpenColorIO as ocio

from usdrender import log
from usdrender.errors import InputError
from usdrender.pipeline.schema import DEFAULT_WORKING_SPACE, ColourSettings
from usdrender.scene.texture_colour import OCIO_ERRORS

DEFAULT_CONFIG = "ocio://default"
# The view a built-in OCIO config offers for an image that is already tone mapped.
UNTONEMAPPED_VIEWS = ("Un-tone-mapped",)
# Colour interop IDs (the ASWF Color Interop Forum's names, which OCIO 2.5+ configs carry and
# OpenImageIO understands) of display encodings a PNG can be tagged with: OpenImageIO writes an
# sRGB chunk, gAMA, or cICP for each. "data" writes no colour chunk at all.
PNG_INTEROP_IDS = ("srgb_rec709_display", "srgb_p3d65_display", "srgbe_p3d65_display",
                   "g22_rec709_display", "g24_rec709_display", "g26_p3d65_display",
                   "pq_rec2020_display", "pq_p3d65_display", "hlg_rec2020_display")


def _load_config(source: str, origin: str) -> ocio.Config:
    try:
        return ocio.Config.CreateFromFile(source)
    except OCIO_ERRORS as exc:
        raise InputError(f"{origin} {source}: cannot load OCIO config ({exc})") from None


class ColourManager:
    """One config and one display transform for a render."""

    def __init__(self, settings: ColourSettings, tone_mapped: bool, warn_twice: bool = True):
        """``tone_mapped``: the pipeline tone maps before the display transform (the view is then
        picked un-tone-mapped, and one that tone maps is warned about unless not ``warn_twice``)."""
        if settings.config:
            self.source, origin = settings.config, "colour.config"
        elif os.environ.get("OCIO"):
            self.source, origin = os.environ["OCIO"], "$OCIO"
        else:
            self.source, origin = DEFAULT_CONFIG, "built-in config"
        self.config = _load_config(self.source, origin)
        cfg = self.config
        displays = list(cfg.getDisplays())
        self.display = settings.display or cfg.getDefaultDisplay()
        if self.display not in displays:
            raise InputError(f"colour.display: {self.display!r} is not a display of "
                             f"{self.source} (displays: {', '.join(displays)})")
        views = list(cfg.getViews(self.display))
        self.view = settings.view or self.pick_view(views, tone_mapped)
        if self.view not in views:
            raise InputError(f"colour.view: {self.view!r} is not a view of display "
                             f"{self.display!r} (views: {', '.join(views)})")
        if cfg.getColorSpace(settings.working_space) is not None:
            self.working_space = cfg.getColorSpace(settings.working_space).getName()
        elif settings.working_space == DEFAULT_WORKING_SPACE and cfg.hasRole("scene_linear"):
            self.working_space = cfg.getRoleColorSpace("scene_linear")
        else:
            raise InputError(f"colour.working_space: {settings.working_space!r} is not a colour "
                             f"space of {self.source}")
        transform = ocio.DisplayViewTransform(src=self.working_space, display=self.display,
                                              view=self.view)
        try:
            self.processor = cfg.getProcessor(transform)
            self.cpu = self.processor.getDefaultCPUProcessor()
        except OCIO_ERRORS as exc:
            raise InputError(f"colour: cannot build the display transform from {self.source} "
                             f"({exc})") from None
        self.png_colour_space = display_encoding(cfg, self.display, self.view)
        self.view_tone_maps = tone_maps(self.cpu)
        if warn_twice and tone_mapped and self.view_tone_maps:
            log.warn(f"colour.view {self.view!r} of {self.display!r} tone maps (it compresses scene "
                     "values above 1), and so does the pipeline's tonemap pass: the image is tone "
                     "mapped twice; set tonemap.operator=none to let the view do it, or choose an "
                     "un-tone-mapped view")

    def texture_colour(self):
        """Texture decoding into this render's working space, with this config."""
        from usdrender.scene.texture_colour import TextureColour

        return TextureColour(self.config, self.working_space)

    def pick_view(self, views: list[str], tone_mapped: bool) -> str:
        """The config's default view; when the pipeline has tone mapped already, the config's
        un-tone-mapped view instead, so the image is not tone mapped twice."""
        if tone_mapped:
            for name in UNTONEMAPPED_VIEWS:
                if name in views:
                    return name
        return self.config.getDefaultView(self.display)

    def apply(self, rgb: np.ndarray) -> np.ndarray:
        """Display-referred values for a float32 H x W x 3 working-space image."""
        out = np.ascontiguousarray(rgb, dtype=np.float32).copy()
        self.cpu.applyRGB(out)
        return out

    def png_metadata(self) -> dict:
        """What tags a display-referred PNG with this display's encoding (no tag when the view
        is Raw, a data space, or an encoding the config does not identify)."""
        return {"oiio:ColorSpace": self.png_colour_space or "data"}

    def describe(self) -> dict:
        return {"config": self.source, "config_name": self.config.getName(),
                "working_space": self.working_space, "display": self.display, "view": self.view,
                "png_colour_space": self.png_colour_space, "view_tone_maps": self.view_tone_maps}


def display_encoding(cfg: ocio.Config, display: str, view: str) -> str | None:
    """The interop ID of what a display/view writes (srgb_rec709_display, ...), None for data
    (a Raw view) and for encodings the config does not identify."""
    name = cfg.getDisplayViewColorSpaceName(display, view)
    space = cfg.getColorSpace(display if name == "<USE_DISPLAY_NAME>" else name)
    if space is None or space.isData():
        return None
    interop = space.getInteropID() if hasattr(space, "getInteropID") else ""  # OCIO 2.5+
    for candidate in (interop, space.getName(), *space.getAliases()):
        if candidate in PNG_INTEROP_IDS:
            return candidate
    return None


def tone_maps(cpu: ocio.CPUProcessor) -> bool:
    """Whether a display transform tone maps, measured: a tone curve compresses highlights (from
    16 to 64 it adds less than half of what it adds from 4 to 16), where a plain encoding
    (sRGB, PQ: about log-like or steeper) does not and a clip adds nothing to either."""
    grey = np.repeat(np.array([[[4.0], [16.0], [64.0]]], dtype=np.float32), 3, axis=2)
    cpu.applyRGB(grey)
    low, mid, high = (float(v) for v in grey[0, :, 1])
    return mid - low > 1e-4 and high - mid < 0.5 * (mid - low)
