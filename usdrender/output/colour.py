"""OpenColorIO set-up: the config ($OCIO, else the built-in default), display, view and the
scene-linear working space the renderer shades in."""

from __future__ import annotations

import os

import numpy as np
import PyOpenColorIO as ocio
from pydantic import BaseModel, ConfigDict

from usdrender.errors import InputError

DEFAULT_CONFIG = "ocio://default"
# USD colours are linear Rec.709 unless a stage says otherwise; scene_linear is the fallback.
DEFAULT_WORKING_SPACE = "Linear Rec.709 (sRGB)"
# The view a built-in OCIO config offers for an image that is already tone mapped.
UNTONEMAPPED_VIEWS = ("Un-tone-mapped",)
# What a config (a missing or broken file, a LUT it names that is missing) makes OCIO raise:
# ExceptionMissingFile is not a subclass of ocio.Exception.
OCIO_ERRORS = (ocio.Exception, ocio.ExceptionMissingFile)


class ColourSettings(BaseModel):
    model_config = ConfigDict(extra="forbid")

    config: str | None = None  # None: $OCIO, else ocio://default
    display: str | None = None  # None: the config's default display
    view: str | None = None  # None: see ColourManager.pick_view
    working_space: str = DEFAULT_WORKING_SPACE


def _load_config(source: str, origin: str) -> ocio.Config:
    try:
        return ocio.Config.CreateFromFile(source)
    except OCIO_ERRORS as exc:
        raise InputError(f"{origin} {source}: cannot load OCIO config ({exc})") from None


class ColourManager:
    """One config and one display transform for a render."""

    def __init__(self, settings: ColourSettings, tone_mapped: bool):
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

    def describe(self) -> dict:
        return {"config": self.source, "config_name": self.config.getName(),
                "working_space": self.working_space, "display": self.display, "view": self.view}
