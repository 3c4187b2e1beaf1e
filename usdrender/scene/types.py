"""Plain-data scene description: numpy arrays and dataclasses, no USD and no GL."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# Unauthored displayColor: the mid grey Storm shows, not the 0.18 of a preview material.
FALLBACK_DISPLAY_COLOR = (0.5, 0.5, 0.5)
# Materials made by usdrender (no bound UsdPreviewSurface) have paths in angle brackets.
FALLBACK_MATERIAL_PREFIX = "<"
# Irradiance (W/m^2 per unit colour, the units of E) where a light's range ends:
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


@dataclass
class MeshArrays:
    """One mesh (or implicit prim, curve, point set) as triangles with per-vertex attributes:
    what scene/meshes.py and its siblings extract, and scene/mesh_cache.py keeps across frames."""

    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    colors: np.ndarray  # (V, 4): rgb, a as the PrimvarSource asked
    indices: np.ndarray
    tri_face: np.ndarray | None = None  # authored face of every triangle, for GeomSubsets
    subdivided: bool = False  # a subdivision surface drawn as its control cage's triangles
    double_sided: bool = False  # drawn double-sided whatever the prim says (curve ribbons)
    bounds: np.ndarray | None = None  # (2, 3) float64 min and max of positions, where known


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
    # per instance: the vertex primvar's rgb / a replaced where instance_primvar_mask has
    # PRIMVAR_RGB / PRIMVAR_A (points' per-point colours, primvars inherited from instance roots)
    instance_primvars: np.ndarray | None = None  # (N, 4) float32
    instance_primvar_mask: int = 0
    # what the ID AOVs name (scene/identity.py): each triangle's authored face (None: the
    # triangle's own index), each instance's label in Scene.instance_labels (-1: none), and
    # (prim path, asset path) pairs with each instance's index into them (None: the mesh's path)
    tri_face: np.ndarray | None = None  # (T,) int, in ``indices``' order
    instance_labels: np.ndarray | None = None  # (N,) int64
    names: tuple[tuple[str, str], ...] = ()
    name_index: np.ndarray | None = None  # (N,) int32
    # (2, 3) float64 min and max of positions where the triangulation found them (on its
    # worker threads, for many meshes at once); None: extract_scene finds them
    local_bounds: np.ndarray | None = None

    @property
    def triangle_count(self) -> int:
        """Triangles drawn: the mesh's triangles times its instances."""
        return int(self.indices.shape[0]) * int(self.instances.shape[0])

    @property
    def world(self) -> np.ndarray:
        """The first instance's transform (the only one for an uninstanced mesh)."""
        return self.instances[0]


@dataclass(frozen=True)
class MaterialGraph:
    """A MaterialX pattern graph as GLSL (usdrender.scene.materialx.graph): statements assigning
    the Surface fields it drives per pixel, reading ``u_graph_param`` (``params``) and the
    images in u_tex[0..] (``images``, TextureRefs); materials of one graph shape share ``code``."""

    code: str
    params: tuple[float, ...]
    images: tuple = ()
    image_colour: tuple[bool, ...] = ()  # per image: a colour (its colour space applies)
    fields: tuple[str, ...] = ()  # UsdPreviewSurface input names driven per pixel


@dataclass
class Material:
    """UsdPreviewSurface inputs, constant values; fallbacks from the UsdPreviewSurface spec."""

    path: str
    diffuse_color: tuple[float, float, float] = (0.18, 0.18, 0.18)
    emissive_color: tuple[float, float, float] = (0.0, 0.0, 0.0)
    use_specular_workflow: bool = False
    specular_color: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # MaterialX standard_surface and open_pbr_surface: the metallic workflow with its dielectric
    # lobe (F0 and F90 alike) tinted by specular_color, the surface's specular weight times its
    # specular colour, where UsdPreviewSurface's is white (docs/materials.md)
    specular_tinted: bool = False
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
    # binding rule (usdrender.scene.materials.binding_rule) -> prims it bound this material to
    bindings: dict = field(default_factory=dict)
    graph: MaterialGraph | None = None  # MaterialX inputs evaluated per pixel

    def per_pixel(self, name: str) -> bool:
        """Whether UsdPreviewSurface input ``name`` varies per pixel (a texture, a primvar
        reader or a MaterialX graph drives it)."""
        return name in self.textures or name in self.rgb_inputs or name in self.a_inputs or (
            self.graph is not None and name in self.graph.fields)

    @property
    def is_fallback(self) -> bool:
        """Made by usdrender for prims without a usable bound material (displayColor)."""
        return self.path.startswith(FALLBACK_MATERIAL_PREFIX)


DISTANT = 0
SPHERE = 1
RECT = 2
DISK = 3
CYLINDER = 4
KIND_NAMES = {DISTANT: "distant", SPHERE: "sphere", RECT: "rect", DISK: "disk", CYLINDER: "cylinder"}
NO_CONE = 4.0  # a cone cutoff (radians) past pi: the light is not cut by a cone


@dataclass
class Light:
    """A light reduced to what the lighting pass evaluates (docs/lights.md).

    ``radiant``: for a distant light the irradiance (W/m^2 per unit colour) it delivers to a
    surface facing it; for the others the radiant intensity (W/sr) along the light's main
    direction seen from afar, radiance times the projected area (pi r^2 for a sphere or disk,
    w h for a rect, 2 r l for a cylinder), so irradiance far away is radiant * cos / d^2.
    ``axis_u``, ``axis_v``: the light's local X and Y in world space, scaled to its half sizes
    (rect: width / 2, height / 2; disk: the radius; cylinder: length / 2 along X and the
    radius; sphere: the radius). ``radius`` is the sphere's or cylinder's world radius, 0 for a
    SphereLight with treatAsPoint (shaded as a point of the same intensity).
    """

    path: str
    kind: int
    color: tuple[float, float, float]
    radiant: float
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    direction: tuple[float, float, float] = (0.0, 0.0, -1.0)  # direction light travels (-Z)
    radius: float = 0.0
    axis_u: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis_v: tuple[float, float, float] = (0.0, 0.0, 0.0)
    diffuse: float = 1.0  # inputs:diffuse and inputs:specular multipliers
    specular: float = 1.0
    cone: tuple[float, float] = (NO_CONE, NO_CONE)  # ShapingAPI: cutoff and smooth start, radians
    focus: float = 0.0
    focus_tint: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ies: int = -1  # index into Scene.ies_profiles, -1: none
    ies_angle_scale: float = 0.0
    ies_scale: float = 1.0  # 1 / the profile's power with shaping:ies:normalize, else 1
    texture: int = -1  # index into Scene.light_textures (RectLight inputs:texture:file), -1: none
    angle: float = 0.0  # DistantLight: half of inputs:angle (radians), the sun's disc; else 0
    # UsdLux ShadowAPI (fallbacks as the schema's): whether the light casts shadows, the colour
    # of its shadowed part, the occluder-to-receiver distance past which it casts none (-1: no
    # limit), the zone before that distance over which shadows fade (<= 0: none), and the
    # exponent of that fade
    shadow_enable: float = 1.0
    shadow_color: tuple[float, float, float] = (0.0, 0.0, 0.0)
    shadow_distance: float = -1.0
    shadow_falloff: float = -1.0
    shadow_falloff_gamma: float = 1.0
    # 1.0: a DISTANT light that shines from ``position``, along the direction to it from each
    # point, with its irradiance at every distance (no falloff): Storm's camera light
    positional: float = 0.0
    source: str = ""  # the file whose spec defines the light, for messages
    group: str = ""  # its light group (usdrender.scene.light_groups), "": none authored


LIGHT_COLUMNS = (("kind", 1), ("color", 3), ("radiant", 1), ("position", 3), ("direction", 3),
                 ("radius", 1), ("axis_u", 3), ("axis_v", 3), ("diffuse", 1), ("specular", 1),
                 ("cone", 2), ("focus", 1), ("focus_tint", 3), ("ies", 1), ("ies_angle_scale", 1),
                 ("ies_scale", 1), ("texture", 1), ("angle", 1), ("shadow_enable", 1), ("shadow_color", 3),
                 ("shadow_distance", 1), ("shadow_falloff", 1), ("shadow_falloff_gamma", 1),
                 ("positional", 1))
_DEFAULTS = Light("", 0, (0.0, 0.0, 0.0), 0.0)


@dataclass
class LightSet:
    """All lights of a scene as arrays (one row per light), so that scenes with 100,000 lights
    upload without a Python loop; indexing and iteration still give ``Light`` records. Columns
    after ``radius`` may be left out (None): they take Light's defaults."""

    paths: list[str]
    kind: np.ndarray  # (N,) int32: DISTANT, SPHERE, RECT, DISK or CYLINDER
    color: np.ndarray  # (N, 3) float64
    radiant: np.ndarray  # (N,) float64, see Light
    position: np.ndarray  # (N, 3) float64
    direction: np.ndarray  # (N, 3) float64, the direction light travels
    radius: np.ndarray  # (N,) float64
    axis_u: np.ndarray | None = None  # (N, 3)
    axis_v: np.ndarray | None = None  # (N, 3)
    diffuse: np.ndarray | None = None  # (N,)
    specular: np.ndarray | None = None  # (N,)
    cone: np.ndarray | None = None  # (N, 2)
    focus: np.ndarray | None = None  # (N,)
    focus_tint: np.ndarray | None = None  # (N, 3)
    ies: np.ndarray | None = None  # (N,) int32
    ies_angle_scale: np.ndarray | None = None  # (N,)
    ies_scale: np.ndarray | None = None  # (N,)
    texture: np.ndarray | None = None  # (N,) int32
    angle: np.ndarray | None = None  # (N,) DistantLight half-angles, radians
    shadow_enable: np.ndarray | None = None  # (N,) 1.0 or 0.0 (ShadowAPI, see Light)
    shadow_color: np.ndarray | None = None  # (N, 3)
    shadow_distance: np.ndarray | None = None  # (N,)
    shadow_falloff: np.ndarray | None = None  # (N,)
    shadow_falloff_gamma: np.ndarray | None = None  # (N,)
    positional: np.ndarray | None = None  # (N,) 1.0 or 0.0 (see Light)
    sources: list[str] | None = None
    groups: list[str] | None = None  # Light.group per light

    def __post_init__(self):
        n = len(self.paths)
        for name, width in LIGHT_COLUMNS:
            if getattr(self, name) is None:
                value = np.asarray(getattr(_DEFAULTS, name), dtype=np.float64)
                setattr(self, name, np.tile(value, (n, 1)).reshape((n,) if width == 1 else (n, width)))
        for name in ("kind", "ies", "texture"):
            setattr(self, name, np.asarray(getattr(self, name), dtype=np.int32).reshape(n))
        if self.sources is None:
            self.sources = [""] * n
        if self.groups is None:
            self.groups = [""] * n

    @classmethod
    def from_lights(cls, lights: list[Light]) -> LightSet:
        def col(name: str, width: int) -> np.ndarray:
            values = [getattr(light, name) for light in lights]
            return np.asarray(values, dtype=np.float64).reshape(len(lights), width)

        columns = {name: col(name, width)[:, 0] if width == 1 else col(name, width)
                   for name, width in LIGHT_COLUMNS}
        return cls([light.path for light in lights], sources=[light.source for light in lights],
                   groups=[light.group for light in lights], **columns)

    def select(self, mask: np.ndarray) -> LightSet:
        keep = np.flatnonzero(mask)
        return LightSet([self.paths[i] for i in keep], sources=[self.sources[i] for i in keep],
                        groups=[self.groups[i] for i in keep],
                        **{name: getattr(self, name)[keep] for name, _ in LIGHT_COLUMNS})

    @classmethod
    def concatenate(cls, sets: list[LightSet]) -> LightSet:
        return cls(sum((s.paths for s in sets), []), sources=sum((s.sources for s in sets), []),
                   groups=sum((s.groups for s in sets), []),
                   **{name: np.concatenate([getattr(s, name) for s in sets]) for name, _ in LIGHT_COLUMNS})

    def __len__(self) -> int:
        return len(self.paths)

    def __getitem__(self, i: int) -> Light:
        def value(name: str, width: int):
            v = getattr(self, name)[i]
            if name in ("kind", "ies", "texture"):
                return int(v)
            return float(v) if width == 1 else tuple(float(x) for x in v)

        return Light(self.paths[i], source=self.sources[i], group=self.groups[i],
                     **{name: value(name, width) for name, width in LIGHT_COLUMNS})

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
    shutter: tuple[float, float] = (0.0, 0.0)  # shutter:open, shutter:close, frames from the frame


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
    group: str = ""  # its light group (usdrender.scene.light_groups), "": none authored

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
class SceneMotion:
    """The scene at the shutter's open and close times beside the frame it renders, for the
    motion AOV (usdrender.scene.motion): per mesh of Scene.meshes, its points and instance
    transforms at open and at close, None where they are the frame's own (static, or motion
    that could not be matched: changed topology). ``rate``: each mesh's motion:blurScale over
    the shutter's length in frames, which turns the displacement into motion per frame."""

    shutter: tuple[float, float]  # open, close: frames from the frame (close > open)
    cameras: tuple[Camera, Camera]  # at open, at close
    positions: list[tuple[np.ndarray | None, np.ndarray | None]]
    instances: list[tuple[np.ndarray | None, np.ndarray | None]]
    rate: np.ndarray  # (meshes,) float64

    @classmethod
    def still(cls, scene: Scene) -> SceneMotion:
        """No motion: every mesh and the camera at both times as at the frame (a render at
        the default time code, which has no times around it)."""
        n = len(scene.meshes)
        return cls((0.0, 1.0), (scene.camera, scene.camera), [(None, None)] * n,
                   [(None, None)] * n, np.ones(n))

    def moving(self) -> int:
        """How many meshes move over the shutter (their points or their transforms)."""
        return sum(any(a is not None for a in (*p, *i))
                   for p, i in zip(self.positions, self.instances, strict=True))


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
    # what lights index (Light.ies, Light.texture): parsed IES profiles (usdrender.scene.ies)
    # and RectLight textures (texture_files.TextureImage)
    ies_profiles: list = field(default_factory=list)
    light_textures: list = field(default_factory=list)
    light_texture_peaks: list = field(default_factory=list)  # max channel of each one's mean
    skeletons: object = None  # usdrender.scene.skel.SkelSummary: what is skinned, for info
    instance_labels: object = None  # usdrender.scene.identity.InstanceLabels of Mesh.instance_labels
    motion: SceneMotion | None = None  # over the shutter; only when a pass needs it (motion AOV)

    @property
    def triangle_count(self) -> int:
        return sum(m.triangle_count for m in self.meshes)
