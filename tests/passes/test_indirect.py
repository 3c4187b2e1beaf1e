"""Indirect diffuse light (docs/lights.md, "Indirect light"): the radiance of a plate lit only
by the light its perpendicular neighbour reflects, against the one-bounce radiosity integral in
numpy, and the second bounce back on the lit plate against the double integral; the later
bounces' solve inside a closed sphere against its closed form; the forward pass (its image and
its `indirect` AOV) and the reduced-resolution gather against the deferred one at full
resolution; a lone lit plane gets none (so the light oracles, which have no second surface, are
unchanged)."""

import numpy as np
import pytest
from helpers.stages import light_prim, ortho_camera, preview_material, square_camera, write_stage

from usdrender.output.images import channels_by_name

pytestmark = pytest.mark.gl

RGB = ("R", "G", "B")
SIZE = 32
E_SUN = 3.0  # the DistantLight's irradiance (angle 0)
RHO_WALL = np.array([0.8, 0.3, 0.1])  # the lit plate: it tints what it lights
RHO_FLOOR = 0.5
MAP_SIZE = 16  # lighting.indirect.size, the default
LAMBERT = ["lighting.shading_model=blinn_phong", "lighting.specular_strength=0"]
INDIRECT = ["lighting.indirect.enable=true", f"lighting.indirect.size={MAP_SIZE}"]
# the floor z = 0, x, y in [-1, 1], seen from +Z; the wall x = -1, z in [0, 2], facing +X; the
# sun travels along -X: it lights the wall face on and grazes the floor (n.l = 0: no direct light)
PLATES = '''
def Mesh "Floor" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
    rel material:binding = </Looks/Floor>
}
'''
WALL = '''
def Mesh "Wall" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-1, -1, 0), (-1, 1, 0), (-1, 1, 2), (-1, -1, 2)]
    rel material:binding = </Looks/Wall>
}
'''
SUN = f'''
def DistantLight "Sun" {{
    float inputs:intensity = {E_SUN}
    float inputs:angle = 0
    float3 xformOp:rotateXYZ = (0, 90, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}}
'''
LOOKS = 'def Scope "Looks" {' + preview_material(
    "Floor", diffuseColor=f"({RHO_FLOOR}, {RHO_FLOOR}, {RHO_FLOOR})") + preview_material(
    "Wall", diffuseColor=f"({', '.join(map(str, RHO_WALL))})") + "}\n"


def plates(folder, wall: bool = True):
    return write_stage(folder, ortho_camera(20.0) + LOOKS + PLATES + (WALL if wall else "") + SUN)


def render(render_to, stage, sets, pipeline="deferred_basic", aovs=("lighting",), size=SIZE):
    out, manifest = render_to(stage, pipeline=pipeline, resolution=f"{size}x{size}",
                              overrides=[*sets, f"aovs=[{', '.join(aovs)}]"])
    assert not manifest["warnings"]
    return [channels_by_name(out / f"{a}.exr", RGB).astype(np.float64) for a in aovs]


def floor_irradiance(x: np.ndarray, n: int, offset=(0.5, 0.5), patch: bool = False) -> np.ndarray:
    """E at floor points (x, 0, 0) from the wall of radiosity rho E_sun, per unit rho: the
    integral of B cos_w cos_f / (pi d^2) over the wall, by the midpoint rule on n x n cells
    (``offset``: where in each cell its sample sits); with ``patch`` each cell is the shader's
    patch, cos_w cos_f A / (d^2 (pi d^2 + A)), the kernel bounded near the wall."""
    h = 2.0 / n
    t = (np.arange(n) + offset[0]) * h - 1.0  # y' over [-1, 1]
    z = (np.arange(n) + offset[1]) * h  # z' over [0, 2]
    y, z = np.meshgrid(t[(t > -1) & (t < 1)], z[(z > 0) & (z < 2)], indexing="ij")
    dx = (x + 1.0)[:, None, None]
    d2 = dx**2 + y**2 + z**2
    area = h * h
    kernel = dx * z / (d2 * (np.pi * d2 + area)) if patch else dx * z / (np.pi * d2 * d2)
    return E_SUN * area * kernel.sum(axis=(1, 2))


def test_the_numpy_integral_converges():
    """The reference: the midpoint rule at 200 x 200 cells agrees with 400 x 400 to 1e-4, down
    to the test's nearest point (0.28 from the wall)."""
    x = np.array([-0.72, 0.0, 0.5])
    np.testing.assert_allclose(floor_irradiance(x, 200), floor_irradiance(x, 400), rtol=1e-4)


def square_integral(c, normal, source_normal, side, n=400):
    """The form factor from a receiver at the origin (``normal``) to the square of ``side``
    centred ``c``, facing ``source_normal``, two sides along normal x source_normal (any, for
    parallel planes, as radiosity.patch_form_factor takes them): the integral of
    cos_x cos_p / (pi d^2) over it by the midpoint rule on n x n cells, clipped to the
    receiver's horizon."""
    t1 = np.cross(normal, source_normal)
    if np.linalg.norm(t1) < 1e-4:
        t1 = np.cross(source_normal, [1.0, 0.0, 0.0] if abs(source_normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(source_normal, t1)
    u = ((np.arange(n) + 0.5) / n - 0.5) * side
    y = c + u[:, None, None] * t1 + u[None, :, None] * t2
    d2 = np.einsum("ijk,ijk->ij", y, y)
    cos_x = np.maximum(0.0, y @ normal)
    cos_p = np.maximum(0.0, -(y @ source_normal))
    return (cos_x * cos_p / (np.pi * d2 * d2)).sum() * (side / n) ** 2


@pytest.mark.parametrize("c, normal, source_normal", [
    ((0.0, 0.5, -0.05), (0, 1, 0), (0, 0, 1)),  # a wall's lowest patch, the floor at its foot
    ((0.0, 0.5, -0.02), (0, 1, 0), (0, 0, 1)),  # ... nearer
    ((0.1, 0.3, -0.3), (0, 1, 0), (0, 0, 1)),  # ... straddling the floor's horizon: clipped
    ((0.4, 1.2, -1.5), (0, 1, 0), (0, 0, 1)),  # ... two sides away: the point's limit
    ((0.3, 0.8, 0.1), (0, 1, 0), (0, -1, 0)),  # facing planes
    ((0.2, 0.5, -0.6), (0, 1, 0), (0, 0.3 / 1.044031, 1 / 1.044031)),  # tilted
])
def test_a_square_patchs_form_factor_is_its_integral(c, normal, source_normal):
    """The surfels' near-field kernel (radiosity.patch_form_factor) is the exact form factor of
    a unit square patch, horizon-clipped, over its area: within 1e-3 of the integral over the
    square, near a join (where the point kernel falls to 0) too."""
    from usdrender.scene.radiosity import patch_form_factor

    c, normal, source_normal = (np.array(v, np.float64) for v in (c, normal, source_normal))
    got = patch_form_factor(c[None], normal[None], source_normal[None], np.ones(1))[0]
    truth = square_integral(c, normal, source_normal, 1.0)
    assert truth > 0.01
    np.testing.assert_allclose(got, truth, rtol=1e-3)


def test_a_square_patch_at_contact_fills_half_the_hemisphere():
    """A floor point 1e-4 in front of a unit wall patch whose lower side lies on the floor
    sees it fill the half of its hemisphere on the wall's side: form factor 1 / 2 (the limit a
    room's floor reaches at its walls' foot), where the point kernel gives nearly 0."""
    from usdrender.scene.radiosity import Patches, patch_form_factor, transfer

    got = patch_form_factor(np.array([[0.0, 0.5, -1e-4]]), np.array([[0.0, 1.0, 0.0]]),
                            np.array([[0.0, 0.0, 1.0]]), np.ones(1))[0]
    np.testing.assert_allclose(got, 0.5, atol=1e-3)
    # in the kernel: the receiver at the origin, the patch's centre 1e-4 behind it
    wall = Patches(np.array([[0.0, 0.5, -1e-4]]), np.array([[0.0, 0.0, 1.0]]), np.ones((1, 3)), np.ones(1))
    np.testing.assert_allclose(transfer(np.zeros((1, 3)), np.array([[0.0, 1.0, 0.0]]), wall), 0.5,
                               atol=1e-3)


def test_a_plate_lit_by_its_neighbours_bounce_is_the_radiosity_integral(render_to, stage_dir):
    """The floor's radiance is rho_f / pi * E, E the one-bounce integral over the lit wall; the
    wall's tint reaches it (colour bleeding). The forward pass gathers per fragment what the
    lighting pass gathers per pixel; at 1/4 of the resolution, upsampled by depth and normal,
    the smooth bounce light stays within 3 %. The indirect AOV is what the shading added: all
    of the floor's light, the sun grazing it. At the wall's foot, nearer than the VPLs' spacing,
    the near field of the gather keeps the integral."""
    stage = plates(stage_dir)
    on, = render(render_to, stage, [*LAMBERT, *INDIRECT, "lighting.indirect.scale=1"])
    columns = np.array([4, 8, 16, 24])
    x = -1.0 + (columns + 0.5) * 2.0 / SIZE
    rows = [SIZE // 2 - 1, SIZE // 2]  # y = -/+ 1/SIZE: within 0.2 % of y = 0 here
    got = on[rows][:, columns].mean(axis=0) / (RHO_FLOOR / np.pi * RHO_WALL)
    truth = floor_irradiance(x, 200)
    # The tolerance: the VPLs are the texels of a 16 x 16 map over the scene's 2 x 2 side, a
    # midpoint rule on cells of about 0.14 units placed where the map's texels fall. The same
    # rule in numpy at any placement of its samples misses the integral by up to `quadrature`;
    # the half-float EXR adds 1e-3.
    n = int(round(2.0 / (2.25 / MAP_SIZE)))
    rules = [floor_irradiance(x, n, (u, v), patch=True) for u in (0.1, 0.5, 0.9) for v in (0.1, 0.5, 0.9)]
    quadrature = np.max(np.abs(np.array(rules) / truth - 1.0))
    assert quadrature < 0.1
    for channel in range(3):
        np.testing.assert_allclose(got[:, channel], truth, rtol=quadrature + 0.01)
    # at the wall's foot (0.03 and 0.09 from it), nearer than the VPLs' spacing, the point
    # kernel alone gave 0.55 and 0.94 of the integral; the maps' texels around the pixel's
    # own, as the squares they are (the gather's near field), give 0.99 and 0.97
    foot = np.array([0, 1])
    near = on[rows][:, foot].mean(axis=0) / (RHO_FLOOR / np.pi * RHO_WALL)
    foot_truth = floor_irradiance(-1.0 + (foot + 0.5) * 2.0 / SIZE, 400)
    np.testing.assert_allclose(near, np.repeat(foot_truth[:, None], 3, axis=1), rtol=0.04)

    full = on
    quarter, indirect = render(render_to, stage, [*LAMBERT, *INDIRECT, "lighting.indirect.scale=4"],
                               aovs=("lighting", "indirect"))
    forward_sets = ["forward.shading_model=blinn_phong", "forward.specular_strength=0",
                    "forward.indirect.enable=true", f"forward.indirect.size={MAP_SIZE}"]
    forward, = render(render_to, stage, forward_sets, pipeline="forward")
    peak = full.max()
    assert peak > 0.01
    np.testing.assert_allclose(forward, full, atol=2e-3 * peak)
    inner = (slice(2, -2), slice(2, -2))  # the upsample clamps at the frame's edges
    np.testing.assert_allclose(quarter[inner], full[inner], rtol=0.03, atol=2e-3 * peak)
    # the AOV is what the shading added (all of it here: no direct light on the floor)
    np.testing.assert_allclose(indirect, quarter, atol=1e-3 * peak)


def test_the_quarter_gather_keeps_the_floors_silhouette(render_to, stage_dir):
    """The plates from above with empty frame around them (3.2 units across: the floor's edge
    x = 1 falls between a gather block's first pixel and its centre, the join x = -1 on a
    block's centre): no floor pixel of the 1/4-resolution gather, upsampled by depth and normal
    read at the pixels it gathered on, is darker than 0.75 x the full-resolution one. Read at
    each block's first pixel, the empty centre's 0 took full weight, a dark rim at the floor's
    edge; gathered at the centre on one pixel's depth, the join's own line got no light. (The
    steep bounce beside the wall, 0.16 to 0.03 over the floor, is interpolated between texels
    0.4 apart: within 0.75-1.6 x here, 3 % where a texel is a smaller share of it.)"""
    stage = write_stage(stage_dir, ortho_camera(32.0) + LOOKS + PLATES + WALL + SUN)
    full, = render(render_to, stage, [*LAMBERT, *INDIRECT, "lighting.indirect.scale=1"])
    quarter, = render(render_to, stage, [*LAMBERT, *INDIRECT, "lighting.indirect.scale=4"])
    floor = full[..., 0] > 0.0
    assert floor.sum() == 20 * 20  # pixels 6 .. 25 each way
    assert (quarter[floor] / full[floor]).min() > 0.75


def test_a_lone_lit_plane_gets_no_indirect_light(render_to, stage_dir):
    """Every VPL of a single plane lies in its plane: exactly 0, so a lit floor renders as
    without indirect light (the analytic light tests' scenes stay as they were)."""
    stage = write_stage(stage_dir, ortho_camera(20.0) + LOOKS + PLATES + '''
def DistantLight "Sun" {
    float inputs:intensity = 3
    float inputs:angle = 0
    float3 xformOp:rotateXYZ = (30, 20, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}
''')
    on, indirect = render(render_to, stage, [*LAMBERT, *INDIRECT], aovs=("lighting", "indirect"))
    off, = render(render_to, stage, LAMBERT)
    assert on.max() > 0.1
    assert np.abs(indirect).max() == 0.0
    np.testing.assert_array_equal(on, off)


def test_a_texel_is_flat_as_far_as_its_neighbours_lie_in_its_plane():
    """flat_texels: 1 for a plane's texels, 0 for a sphere's (normals 20 degrees apart), none
    counted across two views' tiles or from an empty texel, and partly flat for neighbours a
    little out of the plane."""
    from usdrender.gpu.indirect_maps import flat_texels

    side = 4
    tiles = np.zeros((side, 2 * side), int)
    tiles[:, side:] = 1  # two views side by side
    position = np.zeros((side, 2 * side, 4), np.float32)
    normal = np.zeros((side, 2 * side, 4), np.float32)
    y, x = np.mgrid[0:side, 0:side].astype(np.float32)
    position[:, :side, :3] = np.stack([x, y, np.zeros_like(x)], axis=-1)  # a plane z = 0
    normal[:, :side, 2] = 1.0
    angle = np.radians(20.0) * np.stack([x - 1.5, y - 1.5], axis=-1)  # a sphere of radius 3
    sphere = np.stack([np.sin(angle[..., 0]), np.sin(angle[..., 1]),
                       np.cos(angle[..., 0]) * np.cos(angle[..., 1])], axis=-1)
    sphere /= np.linalg.norm(sphere, axis=-1, keepdims=True)
    position[:, side:, :3], normal[:, side:, :3] = 3.0 * sphere, sphere
    flat = flat_texels(position, normal, tiles)
    np.testing.assert_array_equal(flat[:, :side], 1.0)
    np.testing.assert_array_equal(flat[:, side:], 0.0)
    # a texel whose neighbours are empty or in the other tile is not flat
    alone = normal.copy()
    alone[:, :side] = 0.0
    alone[1, side - 1, 2] = 1.0
    assert flat_texels(position, alone, tiles)[1, side - 1] == 0.0
    # a checkerboard 0.01 of the spacing off the plane: half flat (the slope's bound is 0.02)
    raised = position.copy()
    raised[:, :side, 2] = 0.01 * ((x + y) % 2)
    got = flat_texels(raised, normal, tiles)[:, :side]
    np.testing.assert_allclose(got, 1.0 - 0.01 / np.sqrt(1.0001) / 0.02, atol=1e-4)


def test_a_rect_lights_maps_cover_its_hemisphere_once():
    """A rect or disk light's shadow map reaches 75 degrees from its axis; its reflective
    shadow maps are the five cube faces around its axis (hemicube_views), which hold every
    direction of its front hemisphere exactly once (no texel bounces twice), those beyond 75
    degrees too, and whose texels' solid angles (rsm.frag's texel area times cos^3 off each
    face's axis) sum to the five faces' 5/6 of the sphere."""
    from usdrender.gpu.indirect_maps import hemicube_views, hemisphere_map
    from usdrender.gpu.shadow_plan import HEMISPHERE_HALF_ANGLE, ShadowMap, perspective_depth_to_distance

    forward, right = np.array([0.0, -0.6, -0.8]), np.array([1.0, 0.0, 0.0])
    up = np.cross(right, forward)
    position = np.array([0.5, 2.0, -1.0])
    tan_half = np.tan(HEMISPHERE_HALF_ANGLE)
    shadow = ShadowMap(np.eye(4), right, up, 64, 2.0 * tan_half / 64, False,
                       depth_to_distance=perspective_depth_to_distance(0.05, 20.0))
    assert hemisphere_map([shadow])
    views = hemicube_views(3, (1.0, 1.0, 1.0), shadow, position, MAP_SIZE)
    assert len(views) == 5 and all(v.size == MAP_SIZE // 2 and v.light_row == 3 for v in views)
    # Fibonacci directions at 1 m (between the views' near and far planes)
    k = np.arange(4000) + 0.5
    z = 1.0 - 2.0 * k / len(k)
    phi = np.pi * (1.0 + 5.0**0.5) * k
    d = np.stack([np.sqrt(1.0 - z * z) * np.cos(phi), np.sqrt(1.0 - z * z) * np.sin(phi), z], axis=1)
    points = np.c_[position + d, np.ones(len(d))]
    held = np.zeros(len(d), int)
    for view in views:
        clip = points @ view.view_projection.T
        w = clip[:, 3]
        held += (w > 0) & np.all(np.abs(clip[:, :3]) < w[:, None], axis=1)
    front = d @ forward > 1e-3
    assert (held[front] == 1).all()
    assert (d[front] @ forward < np.cos(HEMISPHERE_HALF_ANGLE)).sum() > 100  # beyond the map's reach
    side = MAP_SIZE // 2
    u = (np.arange(side) + 0.5) / side * 2.0 - 1.0
    c = 1.0 / np.sqrt(1.0 + u[:, None] ** 2 + u[None, :] ** 2)
    solid = sum(v.texel_area * (c**3).sum() for v in views)
    np.testing.assert_allclose(solid, 5.0 / 6.0 * 4.0 * np.pi, rtol=0.01)


def test_vpls_are_the_lit_texels_thinned_to_the_block_with_their_flux_kept():
    """Unlit texels are dropped; more lit ones than the uniform block holds are thinned at
    random with the flux scaled up by the ratio, so the total stays (exactly, for equal texels)."""
    from usdrender.gpu.indirect_maps import MAX_VPLS, block_bytes, pack_vpls

    texels = 3000
    position = np.random.default_rng(1).uniform(-1, 1, (texels, 4)).astype(np.float32)
    normal = np.tile(np.float32([0, 0, 1, 0]), (texels, 1))
    flux = np.zeros((texels, 4), np.float32)
    flux[::2, :3] = 0.25  # every other texel lit
    block, count = pack_vpls(position, normal, flux)
    assert count == MAX_VPLS
    np.testing.assert_allclose(block[2, :, :3].sum(axis=0), flux[:, :3].sum(axis=0), rtol=1e-5)
    # each kept VPL is a lit texel, with its own position
    kept = {tuple(p) for p in position[::2]}
    assert all(tuple(p) in kept for p in block[0])
    few = flux.copy()
    few[100:] = 0.0
    block, count = pack_vpls(position, normal, few)
    assert count == 50
    np.testing.assert_array_equal(block[0], position[:100:2])
    # the surfels' VPLs follow the first bounce's in the block; a limit leaves them room
    thinned, count = pack_vpls(position, normal, flux, MAX_VPLS - 256)
    assert count == MAX_VPLS - 256
    data, total = block_bytes(thinned, block)
    packed = np.frombuffer(data, np.float32).reshape(3, MAX_VPLS, 4)
    assert total == MAX_VPLS - 206
    np.testing.assert_array_equal(packed[:, count:total], block)
    assert not packed[:, total:].any()


def sphere_patches(count: int, radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fibonacci points over a sphere, their inward normals and equal shares of its area."""
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    r = np.sqrt(1.0 - z * z)
    phi = k * np.pi * (3.0 - np.sqrt(5.0))
    p = radius * np.c_[r * np.cos(phi), r * np.sin(phi), z]
    return p, -p / radius, np.full(count, 4.0 * np.pi * radius**2 / count)


def test_later_bounces_inside_a_sphere_are_its_closed_form():
    """Inside a closed diffuse sphere every patch sees every other with the form factor
    dA / (4 pi R^2), so whatever lights its first bounce, each bounce k after arrives uniform:
    E = Phi_1 / (4 pi R^2) (1 + rho + ... + rho^(B-1)) for B bounces, Phi_1 the first bounce's
    reflected flux. The surfels' solve meets it within 4 % at 256 surfels (the kernel's near-
    field bound), one bounce exactly the first term, each channel with its own albedo."""
    from usdrender.scene.radiosity import Patches, irradiance, later_bounces

    radius, rho = 1.5, np.array([0.7, 0.5, 0.2])
    p, n, a = sphere_patches(256, radius)
    surfels = Patches(p, n, np.tile(rho, (len(a), 1)), a)
    q, m, b = sphere_patches(1024, radius)
    cap = q[:, 2] > 0.6 * radius  # a lit cap: the first bounce far from uniform
    first = Patches(q[cap], m[cap], np.tile([1.0, 0.5, 0.25], (cap.sum(), 1)), b[cap])
    x, nx, _ = sphere_patches(97, radius * 0.999)
    area = 4.0 * np.pi * radius**2
    for bounces in (1, 2, 4):
        later = later_bounces(surfels, first, bounces)
        got = irradiance(x, nx, first) + irradiance(x, nx, Patches(p, n, later, a))
        truth = first.value.sum(axis=0) / area * sum(rho**k for k in range(bounces))
        np.testing.assert_allclose(got / truth, 1.0, atol=0.04)
        if bounces == 1:
            assert not later.any()


def test_surfels_share_the_surfaces_by_area(stage_dir):
    """The floor and the wall of the plates (4 m^2 each) get half of the surfels each, spread
    over them, with their front faces' normals and their materials' albedos."""
    from pxr import Usd

    from usdrender.scene import extract_scene, resolve_time
    from usdrender.scene.radiosity import sample_surfels

    stage = Usd.Stage.Open(str(plates(stage_dir)))
    scene = extract_scene(stage, resolve_time(stage, None))
    surfels = sample_surfels(scene, 64)
    np.testing.assert_allclose(surfels.area, 8.0 / 64)
    on_floor = np.abs(surfels.position[:, 2]) < 1e-6
    on_wall = np.abs(surfels.position[:, 0] + 1.0) < 1e-6
    assert on_floor.sum() == 32 and on_wall.sum() == 32
    np.testing.assert_allclose(surfels.normal[on_floor], np.tile([0, 0, 1], (32, 1)), atol=1e-6)
    np.testing.assert_allclose(surfels.normal[on_wall], np.tile([1, 0, 0], (32, 1)), atol=1e-6)
    np.testing.assert_allclose(surfels.value[on_wall], np.tile(RHO_WALL, (32, 1)))
    # spread: every quarter of the floor holds some
    quarters = (surfels.position[on_floor, 0] > 0) * 2 + (surfels.position[on_floor, 1] > 0)
    assert np.bincount(quarters, minlength=4).min() >= 4



INSTANCED_QUADS = '''
def PointInstancer "Tiles" {
    rel prototypes = [</Tiles/Quad>]
    int[] protoIndices = [0, 0, 0]
    point3f[] positions = [(0, 0, 0), (5, 0, 0), (10, 0, 0)]
    float3[] scales = [(1, 1, 1), (2, 2, 1), (3, 3, 1)]
    def Mesh "Quad" {
        uniform token subdivisionScheme = "none"
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    }
}
'''


def test_surfels_share_instances_by_area_a_chunk_at_a_time(stage_dir, monkeypatch):
    """A PointInstancer's quads of 1, 4 and 9 m^2 get 10, 40 and 90 of 140 surfels, inside each
    instance; the area pass taking one triangle at a time (bounded memory for any instance
    count) gives the same surfels."""
    from pxr import Usd

    from usdrender.scene import extract_scene, radiosity, resolve_time

    stage = Usd.Stage.Open(str(write_stage(stage_dir, ortho_camera(20.0) + INSTANCED_QUADS)))
    scene = extract_scene(stage, resolve_time(stage, None))
    surfels = radiosity.sample_surfels(scene, 140)
    np.testing.assert_allclose(surfels.area, 14.0 / 140)
    x = surfels.position[:, 0]
    counts = [((x >= lo) & (x <= hi)).sum() for lo, hi in ((0, 1), (5, 7), (10, 13))]
    assert counts == [10, 40, 90]
    np.testing.assert_allclose(surfels.position[:, 2], 0.0, atol=1e-9)
    np.testing.assert_allclose(surfels.normal, np.tile([0, 0, 1], (140, 1)), atol=1e-9)
    monkeypatch.setattr(radiosity, "CHUNK_TRIANGLES", 1)
    again = radiosity.sample_surfels(scene, 140)
    np.testing.assert_array_equal(again.position, surfels.position)

SIDE_CAMERA = ortho_camera(20, "(5, 0, 1)", rotate_xyz="(0, 90, 0)")


def plate_cells(n: int) -> tuple[float, tuple, tuple]:
    """The midpoint rule's cells on n x n per plate: their side, the floor's (x, y) and the
    wall's (y, z) centres, flattened."""
    h = 2.0 / n
    t = (np.arange(n) + 0.5) * h
    floor = tuple(g.ravel() for g in np.meshgrid(t - 1.0, t - 1.0, indexing="ij"))
    wall = tuple(g.ravel() for g in np.meshgrid(t - 1.0, t, indexing="ij"))
    return h, floor, wall


def floor_wall_kernel(px, py, qy, qz, h: float) -> np.ndarray:
    """(floor points, wall points): the point kernel cos cos / (pi d^2) between floor points
    (px, py, 0) and wall points (-1, qy, qz), times a cell's area h^2 (symmetric: either way)."""
    dx, dy, dz = px[:, None] + 1.0, py[:, None] - qy[None], qz[None]
    d2 = dx**2 + dy**2 + dz**2
    return dx * dz / (np.pi * d2 * d2) * h * h  # cos_w = dx/d, cos_f = dz/d


def wall_pixels() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rows and columns of SIDE_CAMERA's image on the wall, and their points' y and z."""
    rows, columns = np.array([8, 16, 24]), np.array([8, 16, 24])
    y = 1.0 - (rows + 0.5) * 2.0 / SIZE
    z = 2.0 - (columns + 0.5) * 2.0 / SIZE
    yy, zz = np.meshgrid(y, z, indexing="ij")
    return rows, columns, yy.ravel(), zz.ravel()


def wall_second_bounce(y: np.ndarray, z: np.ndarray, n: int = 48) -> np.ndarray:
    """E at wall points (-1, y, z) from the floor's radiosity rho_f E_1, E_1 the floor's
    irradiance from the sunlit wall (radiosity rho_w E_sun), per unit rho_w rho_f: two
    midpoint rules on n x n cells of each plate."""
    h, (fx, fy), (wy, wz) = plate_cells(n)
    e1 = E_SUN * floor_wall_kernel(fx, fy, wy, wz, h).sum(axis=1)
    return (floor_wall_kernel(fx, fy, y, z, h) * e1[:, None]).sum(axis=0)


def test_the_second_bounce_reaches_the_sunlit_wall_back_from_the_floor(render_to, stage_dir):
    """Seen face on, the sunlit wall's `indirect` AOV is the floor's reflection of what the
    wall gave it (the floor itself is unlit: the sun grazes it): 0 with one bounce, with two
    the double radiosity integral rho_w^2 rho_f / pi E_2 within 8 % (2-6 % under it: the 256 surfels' share of
    the plates is 0.03 m^2, and their kernel's near-field bound). The forward pass's indirect
    AOV is the lighting pass's, and with the lobes it sums to its lighting."""
    stage = write_stage(stage_dir, SIDE_CAMERA + LOOKS + PLATES + WALL + SUN)
    sets = [*LAMBERT, "lighting.indirect.enable=true", "lighting.indirect.scale=1"]
    one, = render(render_to, stage, [*sets, "lighting.indirect.bounces=1"], aovs=("indirect",))
    assert np.abs(one).max() == 0.0
    two, = render(render_to, stage, [*sets, "lighting.indirect.bounces=2"], aovs=("indirect",))
    rows, columns, y, z = wall_pixels()
    truth = wall_second_bounce(y, z)[:, None] * (RHO_WALL**2 * RHO_FLOOR / np.pi)
    got = two[rows][:, columns].reshape(-1, 3)
    np.testing.assert_allclose(got / truth, 1.0, atol=0.08)

    forward_sets = ["forward.shading_model=blinn_phong", "forward.specular_strength=0",
                    "forward.indirect.enable=true", "forward.indirect.bounces=2"]
    lighting, indirect, *lobes = render(
        render_to, stage, forward_sets, pipeline="forward",
        aovs=("lighting", "indirect", "diffuse", "specular", "emission"))
    peak = two.max()
    np.testing.assert_allclose(indirect, two, atol=2e-3 * peak)
    np.testing.assert_allclose(sum(lobes) + indirect, lighting, atol=2e-3 * lighting.max())
    assert lighting.max() > 10.0 * peak  # the wall's direct light is in the lobes


def test_a_nested_map_takes_over_its_footprint_from_the_outer_one():
    """A distant light's map over a 40 m plane and its nested map over the 4 m the camera sees:
    the outer map's texels inside the nested footprint are left out, so the plane's reflected
    flux is counted once (within the outer texels the footprint's edge cuts) and the VPLs near
    the camera are the nested map's, 16 x finer in area."""
    from usdrender.gpu.indirect_maps import RsmView, leave_out_nested
    from usdrender.gpu.shadow_plan import visibility_map

    bounds = (np.array([-20.0, -20.0, -1.0]), np.array([20.0, 20.0, 1.0]))
    seen = (np.array([-2.0, -2.0, -1.0]), np.array([2.0, 2.0, 1.0]))
    sky = np.array([0.0, 0.0, 1.0])  # the light travels down onto the plane z = 0
    outer, inner = (visibility_map(sky, box, bounds, MAP_SIZE) for box in (bounds, seen))
    assert inner.texel < outer.texel / 4
    views = [RsmView(0, (1.0, 1.0, 1.0), outer.view_projection, MAP_SIZE, True, outer.texel**2,
                     (0.0, 0.0, 0.0), inner.view_projection),
             RsmView(0, (1.0, 1.0, 1.0), inner.view_projection, MAP_SIZE, True, inner.texel**2,
                     (0.0, 0.0, 0.0))]
    # the atlas as _render reads it back: one row of two tiles, each texel where its centre's
    # ray meets the plane, its flux its area (unit irradiance, albedo 1)
    y, x = np.divmod(np.arange(MAP_SIZE * 2 * MAP_SIZE), 2 * MAP_SIZE)
    tile = x // MAP_SIZE
    ndc = np.c_[((x % MAP_SIZE) + 0.5) / MAP_SIZE * 2 - 1, (y + 0.5) / MAP_SIZE * 2 - 1,
                np.zeros(len(x)), np.ones(len(x))]
    position = np.zeros((len(x), 4))
    for k, view in enumerate(views):
        world = ndc[tile == k] @ np.linalg.inv(view.view_projection).T
        position[tile == k, :2] = world[:, :2] / world[:, 3:4]
    flux = np.zeros((len(x), 4))
    flux[:, :3] = np.where(tile == 0, outer.texel**2, inner.texel**2)[:, None]
    normal = np.tile([0.0, 0.0, 1.0, 0.0], (len(x), 1))
    _, _, kept = leave_out_nested(views, position, normal, flux)
    assert np.array_equal(kept[tile == 1], flux[tile == 1])  # the nested map keeps all
    inside = np.all(np.abs(position[:, :2]) < 2.0 * inner.texel * MAP_SIZE / 4, axis=1)
    assert not kept[(tile == 0) & inside].any()
    total = (outer.texel * MAP_SIZE) ** 2
    edge = 4 * inner.texel * MAP_SIZE * outer.texel / 2  # the cut outer texels, at most
    assert abs(kept[:, 0].sum() - total) < edge
    assert edge < 0.03 * total


SKY = '''
def DomeLight "Sky" {
    float inputs:intensity = 1
}
'''


@pytest.mark.parametrize("occlusion", [False, True], ids=["own_sky_maps", "occlusion_maps"])
def test_the_domes_light_bounces_off_the_floor_onto_the_wall(render_to, stage_dir, occlusion):
    """Under a uniform white sky (radiance 1), with one bounce and `dome`, the wall's
    `indirect` AOV is the floor's reflection of the sky it sees: B_f = rho_f pi (1 - F_fw),
    F_fw the floor point's form factor to the wall (the sky the wall hides), and the wall gets
    rho_w / pi of the integral of B_f over the floor. Met within 6 % (0.3-3 % over it: the 24
    sky directions' and the surfels' quadrature); the same integral without the wall's
    occlusion of the sky is 22-36 % over the render. Without `dome` the sky bounces nothing.
    With the dome occlusion on, the surfels read its maps (32 directions) instead of drawing
    their own, to the same tolerance."""
    stage = write_stage(stage_dir, SIDE_CAMERA + LOOKS + PLATES + WALL + SKY)
    sets = [*LAMBERT, "lighting.indirect.enable=true", "lighting.indirect.scale=1",
            "lighting.indirect.bounces=1", f"lighting.dome_occlusion.enable={str(occlusion).lower()}"]
    if not occlusion:  # the same either way
        off, = render(render_to, stage, sets, aovs=("indirect",))
        assert np.abs(off).max() == 0.0
    out, manifest = render_to(stage, pipeline="deferred_basic", resolution=f"{SIZE}x{SIZE}",
                              overrides=[*sets, "lighting.indirect.dome=true", "aovs=[indirect]"])
    assert manifest["stats"]["indirect_maps"]["sky_maps"] == ("dome_visibility" if occlusion else "own")
    on = channels_by_name(out / "indirect.exr", RGB).astype(np.float64)
    rows, columns, y, z = wall_pixels()
    h, (fx, fy), (wy, wz) = plate_cells(48)
    hidden = floor_wall_kernel(fx, fy, wy, wz, h).sum(axis=1)  # F_fw: the floor's view of the wall
    assert 0.1 < hidden.mean() < 0.3
    to_wall = floor_wall_kernel(fx, fy, y, z, h)  # (floor cell, wall point): E per unit B
    truth = (to_wall * (RHO_FLOOR * np.pi * (1.0 - hidden))[:, None]).sum(axis=0)
    unoccluded = (to_wall * RHO_FLOOR * np.pi).sum(axis=0)
    got = on[rows][:, columns].reshape(-1, 3) / (RHO_WALL / np.pi)
    np.testing.assert_allclose(got / truth[:, None], 1.0, atol=0.06)
    assert np.abs(got / truth[:, None] - 1).mean() < np.abs(got / unoccluded[:, None] - 1).mean()


def inward_sphere(radius: float, rings: int = 16, segments: int = 32) -> str:
    """A closed sphere mesh whose faces look inward (their normals toward its centre), as usda."""
    theta = np.linspace(0.0, np.pi, rings + 1)[1:-1]
    phi = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    t, f = np.meshgrid(theta, phi, indexing="ij")
    ring_points = radius * np.stack([np.sin(t) * np.cos(f), np.cos(t), np.sin(t) * np.sin(f)], -1)
    points = np.concatenate([[[0.0, radius, 0.0]], ring_points.reshape(-1, 3), [[0.0, -radius, 0.0]]])
    ring = lambda r, s: 1 + r * segments + s % segments  # noqa: E731
    faces = [(0, ring(0, s), ring(0, s + 1)) for s in range(segments)]
    faces += [(ring(r, s), ring(r + 1, s), ring(r + 1, s + 1), ring(r, s + 1))
              for r in range(rings - 2) for s in range(segments)]
    last = len(points) - 1
    faces += [(last, ring(rings - 2, s + 1), ring(rings - 2, s)) for s in range(segments)]
    return f'''
def Mesh "Shell" (prepend apiSchemas = ["MaterialBindingAPI"]) {{
    uniform token subdivisionScheme = "none"
    int[] faceVertexCounts = [{", ".join(str(len(x)) for x in faces)}]
    int[] faceVertexIndices = [{", ".join(str(i) for x in faces for i in x)}]
    point3f[] points = [{", ".join(f"({p[0]:.6f}, {p[1]:.6f}, {p[2]:.6f})" for p in points)}]
    rel material:binding = </Looks/Shell>
}}
'''


def split_sum(table: np.ndarray, n_dot_v: np.ndarray, roughness: float) -> np.ndarray:
    """(..., 3) the BRDF table's A, B and C at each n.v and one roughness, sampled as the GPU
    does: linearly between texel centres (i + 0.5) / N, clamped at the edges."""
    size = table.shape[0]
    centres = (np.arange(size) + 0.5) / size
    rows = np.stack([[np.interp(roughness, centres, table[:, i, c]) for c in range(3)]
                     for i in range(size)])  # (n.v, 3) at this roughness
    return np.stack([np.interp(n_dot_v, centres, rows[:, c]) for c in range(3)], -1)


SHELL_RHO, SHELL_ROUGHNESS, BALL_F0, BALL_ROUGHNESS = 0.5, 1.0, 0.9, 0.7


def test_the_specular_lobe_reflects_a_uniform_bounce_by_its_directional_albedo(render_to, stage_dir):
    """Inside a closed diffuse sphere lit by a small bulb near its centre the first bounce
    arrives nearly uniform (every patch sees every other with the form factor dA / 4 pi R^2):
    radiance L from every direction. A rough metal ball inside (no diffuse lobe: its indirect
    light is its specular's alone) then reflects L (f0 A + f90 B) of the split sum's table at
    each pixel's n.v, and the shell's own pixels L (rho ((1 - f0) - (f90 - f0) C) + f0 A + f90 B).
    L is read off the shell, so the ball's ratio checks the specular's incident light, mean
    radiance about the lobe's direction D over the horizon (2 E_D / (pi (1 + N.D))), against
    the diffuse's: 1.02-1.04 over the ball's upper half at n.v from 0.2 to 1 (its underside sees
    the patch of shell its own shadow darkens), within 5 % and 4 % of each other whatever the
    view; without the horizon's share taken out it would fall with n.v. Before the specular
    lobe took indirect light, the ball's was 0 (a metal reflects no diffuse light). The forward
    pass, per fragment, gives the ball the same within 2 %."""
    from usdrender.gpu.brdf_lut import brdf_lut

    looks = 'def Scope "Looks" {' + preview_material(
        "Shell", diffuseColor=f"({SHELL_RHO}, {SHELL_RHO}, {SHELL_RHO})", roughness=SHELL_ROUGHNESS) + \
        preview_material("Ball", diffuseColor=f"({BALL_F0}, {BALL_F0}, {BALL_F0})", metallic=1.0,
                         roughness=BALL_ROUGHNESS) + "}\n"
    ball = '''
def Sphere "Ball" (prepend apiSchemas = ["MaterialBindingAPI"]) {
    double radius = 0.3
    double3 xformOp:translate = (0, -1, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
    rel material:binding = </Looks/Ball>
}
'''
    bulb = light_prim("SphereLight", "Bulb", "\n".join(["    float inputs:intensity = 300",
                                                        "    float inputs:radius = 0.05"]))
    camera = square_camera("(0, -0.6, 1.6)", focal=30)
    stage = write_stage(stage_dir, camera + looks + inward_sphere(2.0) + ball + bulb)
    out, manifest = render_to(stage, pipeline="deferred_basic", resolution="48x48", overrides=[
        "lighting.indirect.enable=true", "lighting.indirect.scale=1", "aovs=[indirect, normal, position]"])
    assert not manifest["warnings"]
    indirect = channels_by_name(out / "indirect.exr", RGB).astype(np.float64)
    normal, position = (channels_by_name(out / f"{name}.exr", tuple(f"{prefix}.{k}" for k in "xyz"))
                        .astype(np.float64) for name, prefix in (("normal", "N"), ("position", "P")))
    radius = np.linalg.norm(position, axis=-1)
    from_ball = np.linalg.norm(position - [0.0, -1.0, 0.0], axis=-1)
    view = np.array([0.0, -0.6, 1.6]) - position
    n_dot_v = np.clip(np.einsum("hwk,hwk->hw", normal, view) / np.linalg.norm(view, axis=-1), 0.0, 1.0)
    table = brdf_lut()
    shell = radius > 1.9
    a, b, c = np.moveaxis(split_sum(table, n_dot_v[shell], SHELL_ROUGHNESS), -1, 0)
    f0 = ((1.0 - 1.5) / (1.0 + 1.5)) ** 2
    uniform = indirect[shell] / (SHELL_RHO * ((1.0 - f0) - (1.0 - f0) * c) + f0 * a + b)[:, None]
    L = np.median(uniform, axis=0)
    assert L.min() > 0.05
    np.testing.assert_allclose(uniform / L, 1.0, atol=0.06)  # uniform, within the maps' texels
    upper = (from_ball < 0.31) & (normal[..., 1] > 0.0)  # its underside sees its shadow's patch
    assert upper.sum() > 100 and np.ptp(n_dot_v[upper]) > 0.6
    a, b, _ = np.moveaxis(split_sum(table, n_dot_v[upper], BALL_ROUGHNESS), -1, 0)
    ratio = indirect[upper] / (L * (BALL_F0 * (a + b))[:, None])
    np.testing.assert_allclose(ratio, 1.0, atol=0.05)
    assert np.ptp(ratio) < 0.04  # whatever the view: the horizon's share of the lobe is taken out
    forward, = render(render_to, stage, ["forward.indirect.enable=true"], pipeline="forward",
                      aovs=("indirect",), size=48)  # per fragment, the same sums
    np.testing.assert_allclose(forward[upper], indirect[upper], rtol=0.02)
