"""Plain-data scene description: numpy arrays and dataclasses, no USD and no GL."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# Unauthored displayColor: the mid grey Storm shows, not the 0.18 of a preview material.
FALLBACK_DISPLAY_COLOR = (0.5, 0.5, 0.5)
# Materials made by usdrender (no bound UsdPreviewSurface) have paths in angle brackets.
FALLBACK_MATERIAL_PREFIX = "<"
# Irradiance (W/m^2 per unit colour, the units of E) where a sphere light's range ends:
# a white Lambert surface under it reads 0.01 / pi, about 8.3 stops below one under E = pi.
DEFAULT_CUTOFF = 0.01


@dataclass(frozen=True)
class PrimvarSource:
    """The primvars a mesh's per-vertex ``colors`` (vec4) carry for its material's
    UsdPrimvarReaders: rgb from a float3 reader, a from a float reader, each the reader's
    fallback where the mesh lacks the primvar; None: no such reader (rgb white, a 1)."""

    rgb: str | None = None
    rgb_fallback: tuple[float, float, float] = (1.0, 1.0, 1.0)
    a: str | None = None
    a_fallback: float = 1.0

    def vertex_value(self) -> tuple[float, float, float, float]:
        """The vertex colour where the mesh has neither primvar."""
        return (*self.rgb_fallback, self.a_fallback)


# Bits of Group.primvars: the vertex colour's rgb / a hold what the group's material reads.
PRIMVAR_RGB = 1
PRIMVAR_A = 2


@dataclass(frozen=True)
class Group:
    """A run of triangles sharing one material (a GeomSubset, or the whole mesh)."""

    start: int  # first triangle
    count: int
    material: int  # index into Scene.materials
    # PRIMVAR_RGB | PRIMVAR_A where the mesh's vertex colour holds the primvars this group's
    # material reads; a GeomSubset's material reading other primvars gets its readers' fallbacks
    primvars: int = PRIMVAR_RGB | PRIMVAR_A


@dataclass
class Mesh:
    """A triangulated mesh in its own object space, drawn once per instance transform."""

    path: str
    positions: np.ndarray  # (V, 3) float32
    normals: np.ndarray  # (V, 3) float32, unit length
    uvs: np.ndarray  # (V, 2) float32
    colors: np.ndarray  # (V, 4) float32, the material's primvar readers' values (PrimvarSource)
    indices: np.ndarray  # (T, 3) uint32, counter-clockwise front faces, sorted by group
    instances: np.ndarray  # (N, 4, 4) float64 object-to-world, USD row-vector convention
    groups: tuple[Group, ...]
    double_sided: bool = False

    @property
    def triangle_count(self) -> int:
        """Triangles drawn: the mesh's triangles times its instances."""
        return int(self.indices.shape[0]) * int(self.instances.shape[0])

    @property
    def world(self) -> np.ndarray:
        """The first instance's transform (the only one for an uninstanced mesh)."""
        return self.instances[0]


@dataclass
class Material:
    """UsdPreviewSurface inputs, constant values; fallbacks from the UsdPreviewSurface spec."""

    path: str
    diffuse_color: tuple[float, float, float] = (0.18, 0.18, 0.18)
    emissive_color: tuple[float, float, float] = (0.0, 0.0, 0.0)
    use_specular_workflow: bool = False
    specular_color: tuple[float, float, float] = (0.0, 0.0, 0.0)
    metallic: float = 0.0
    roughness: float = 0.5
    clearcoat: float = 0.0
    clearcoat_roughness: float = 0.01
    opacity: float = 1.0
    opacity_threshold: float = 0.0
    ior: float = 1.5
    occlusion: float = 1.0
    # UsdPreviewSurface input name -> texture driving it (usdrender.scene.textures.TextureRef)
    textures: dict = field(default_factory=dict)
    uv_primvar: str = "st"
    # UsdPrimvarReader_float3/_float inputs: the primvars the vertex colour's rgb and a carry,
    # and the inputs each feeds (those inputs' constants above hold the readers' fallbacks)
    primvars: PrimvarSource = field(default_factory=PrimvarSource)
    rgb_inputs: tuple[str, ...] = ()
    a_inputs: tuple[str, ...] = ()

    @property
    def is_fallback(self) -> bool:
        """Made by usdrender for prims without a usable bound material (displayColor)."""
        return self.path.startswith(FALLBACK_MATERIAL_PREFIX)


DISTANT = 0
SPHERE = 1


@dataclass
class Light:
    """A light reduced to what the lighting pass evaluates.

    For a distant light ``radiant`` is the irradiance (W/m^2 per unit colour) it delivers to a
    surface facing it; for a sphere light it is the radiant intensity (W/sr) of the equivalent
    point source, so irradiance at distance d is radiant * cos / d^2.
    """

    path: str
    kind: int
    color: tuple[float, float, float]
    radiant: float
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    direction: tuple[float, float, float] = (0.0, 0.0, -1.0)  # direction light travels
    radius: float = 0.0


@dataclass
class LightSet:
    """All lights of a scene as arrays (one row per light), so that scenes with 100,000 lights
    upload without a Python loop; indexing and iteration still give ``Light`` records."""

    paths: list[str]
    kind: np.ndarray  # (N,) int32: DISTANT or SPHERE
    color: np.ndarray  # (N, 3) float64
    radiant: np.ndarray  # (N,) float64, see Light
    position: np.ndarray  # (N, 3) float64
    direction: np.ndarray  # (N, 3) float64, the direction light travels
    radius: np.ndarray  # (N,) float64

    @classmethod
    def from_lights(cls, lights: list[Light]) -> LightSet:
        def col(name: str, width: int) -> np.ndarray:
            values = [getattr(light, name) for light in lights]
            return np.asarray(values, dtype=np.float64).reshape(len(lights), width)

        return cls([light.path for light in lights],
                   np.asarray([light.kind for light in lights], dtype=np.int32).reshape(-1),
                   col("color", 3), col("radiant", 1)[:, 0], col("position", 3),
                   col("direction", 3), col("radius", 1)[:, 0])

    def select(self, mask: np.ndarray) -> LightSet:
        keep = np.flatnonzero(mask)
        return LightSet([self.paths[i] for i in keep], self.kind[keep], self.color[keep],
                        self.radiant[keep], self.position[keep], self.direction[keep],
                        self.radius[keep])

    def __len__(self) -> int:
        return len(self.paths)

    def __getitem__(self, i: int) -> Light:
        return Light(self.paths[i], int(self.kind[i]), tuple(self.color[i].tolist()),
                     float(self.radiant[i]), tuple(self.position[i].tolist()),
                     tuple(self.direction[i].tolist()), float(self.radius[i]))

    def __iter__(self):
        return (self[i] for i in range(len(self)))


@dataclass
class Camera:
    """A camera in USD terms; projection is made per output aspect by usdrender.scene.camera."""

    path: str
    world: np.ndarray  # (4, 4) camera-to-world, row-vector convention
    projection: str = "perspective"  # or "orthographic"
    focal_length: float = 50.0
    horizontal_aperture: float = 20.955
    vertical_aperture: float = 15.2908
    horizontal_aperture_offset: float = 0.0
    vertical_aperture_offset: float = 0.0
    near: float = 1.0
    far: float = 1_000_000.0
    exposure_scale: float = 1.0  # UsdGeomCamera.ComputeLinearExposureScale(): scales radiance
    clipping_planes: tuple[tuple[float, float, float, float], ...] = ()  # camera space, keep >= 0


@dataclass
class Dome:
    """A UsdLux DomeLight: the environment at infinity, lit from its texture or, without one,
    a uniform sky of its colour (usdrender.scene.dome; the IBL is docs/lights.md's)."""

    path: str
    radiance: tuple[float, float, float]  # intensity * 2^exposure * color (* blackbody)
    rotation: np.ndarray  # (3, 3) dome-to-world, column vectors, poleAxis included
    diffuse: float = 1.0  # inputs:diffuse and inputs:specular multipliers
    specular: float = 1.0
    texture: str | None = None  # the resolved file, None: a uniform sky
    format: str = "latlong"  # the texture's layout (automatic resolved; usdrender.scene.envmap)
    image: object = None  # usdrender.scene.texture_files.TextureImage, decoded once per run

    @property
    def resolution(self) -> tuple[int, int] | None:
        """The texture's width and height in pixels."""
        if self.image is None:
            return None
        h, w = self.image.pixels.shape[:2]
        return int(w), int(h)

    @property
    def emits(self) -> bool:
        return max(self.radiance) > 0.0 and max(self.diffuse, self.specular) > 0.0


@dataclass
class Scene:
    meshes: list[Mesh]
    materials: list[Material]
    lights: LightSet
    camera: Camera
    bounds: tuple[np.ndarray, np.ndarray]  # world-space min, max
    metadata: dict = field(default_factory=dict)
    texture_files: object = None  # usdrender.scene.texture_files.TextureFiles, decoded images
    domes: tuple[Dome, ...] = ()  # the stage's DomeLights, summed by the lighting

    @property
    def triangle_count(self) -> int:
        return sum(m.triangle_count for m in self.meshes)
