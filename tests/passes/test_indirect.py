"""One bounce of indirect diffuse light (docs/lights.md, "Indirect light"): the radiance of a
plate lit only by the light its perpendicular neighbour reflects, against the one-bounce
radiosity integral in numpy; the forward pass and the reduced-resolution gather against the
deferred one at full resolution; a lone lit plane gets none (so the light oracles, which have no
second surface, are unchanged)."""

import numpy as np
import pytest
from helpers.stages import ortho_camera, preview_material, write_stage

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


def render(render_to, stage, sets, pipeline="deferred_basic", aovs=("lighting",)):
    out, manifest = render_to(stage, pipeline=pipeline, resolution=f"{SIZE}x{SIZE}",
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


def test_a_plate_lit_by_its_neighbours_bounce_is_the_radiosity_integral(render_to, stage_dir):
    """The floor's radiance is rho_f / pi * E, E the one-bounce integral over the lit wall; the
    wall's tint reaches it (colour bleeding). The forward pass gathers per fragment what the
    lighting pass gathers per pixel; at 1/4 of the resolution, upsampled by depth, the smooth
    bounce light stays within 3 %. The indirect AOV is what the shading added: all of the
    floor's light, the sun grazing it."""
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


def test_vpls_are_the_lit_texels_thinned_to_the_block_with_their_flux_kept():
    """Unlit texels are dropped; more lit ones than the uniform block holds are thinned at
    random with the flux scaled up by the ratio, so the total stays (exactly, for equal texels)."""
    from usdrender.gpu.indirect_maps import MAX_VPLS, pack_vpls

    texels = 3000
    position = np.random.default_rng(1).uniform(-1, 1, (texels, 4)).astype(np.float32)
    normal = np.tile(np.float32([0, 0, 1, 0]), (texels, 1))
    flux = np.zeros((texels, 4), np.float32)
    flux[::2, :3] = 0.25  # every other texel lit
    data, count = pack_vpls(position, normal, flux)
    block = np.frombuffer(data, np.float32).reshape(3, MAX_VPLS, 4)
    assert count == MAX_VPLS
    np.testing.assert_allclose(block[2, :, :3].sum(axis=0), flux[:, :3].sum(axis=0), rtol=1e-5)
    # each kept VPL is a lit texel, with its own position
    kept = {tuple(p) for p in position[::2]}
    assert all(tuple(p) in kept for p in block[0])
    few = flux.copy()
    few[100:] = 0.0
    data, count = pack_vpls(position, normal, few)
    assert count == 50
    np.testing.assert_array_equal(np.frombuffer(data, np.float32).reshape(3, MAX_VPLS, 4)[0, :count],
                                  position[:100:2])
