"""The parameters of shadow maps, as plain data (pydantic, no GL, no USD): pipelines validate
them without either."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class ShadowSettings(BaseModel):
    """How many shadow maps and how fine (docs/lights.md, Shadows); which lights cast comes from
    the stage (UsdLux ShadowAPI). A pipeline gives these under a shading pass's ``shadows`` key
    or in a ``shadows`` pass of its own."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)

    enable: bool = Field(True, description="render the shadows the stage's lights ask for")
    cascade_size: int = Field(1024, ge=64, le=8192, description=(
        "texels per side of each DistantLight cascade"))
    local_size: int = Field(512, ge=32, le=8192, description=(
        "texels per side of a spot, rect or disk light's perspective map, at most: a light "
        "whose range covers few pixels gets fewer"))
    cube_size: int = Field(256, ge=32, le=4096, description=(
        "texels per side of each face of a sphere or cylinder light's cube map, at most: a "
        "light whose range covers few pixels gets fewer"))
    cascades: int = Field(4, ge=1, le=8, description="cascades per DistantLight")
    split: float = Field(0.75, ge=0.0, le=1.0, description=(
        "cascade split: 0 uniform in depth, 1 logarithmic (the practical split's lambda)"))
    budget: int = Field(8, ge=0, le=256, description=(
        "most lights shadowed per frame: DistantLights first, then by screen-space importance "
        "(range-sphere area on screen x intensity); the rest unshadowed, counted in render.json"))
    max_distance: float = Field(0.0, ge=0.0, description=(
        "how far from the camera the cascades reach (0: to the end of the scene)"))
    aov_lights: list[str] = Field(default_factory=list, max_length=3, description=(
        "up to 3 light paths whose lit fraction the shadow AOV also writes, one channel each, "
        "named after the path (/Lights/Sun: Lights_Sun)"))

    @property
    def casts(self) -> bool:
        """Whether any map can be made with these settings."""
        return self.enable and self.budget > 0
