"""Environment maps in numpy: the UsdLux lat-long convention, conversion of every
``inputs:texture:format`` to it, rotation into another frame, and the SH9 irradiance.

The lat-long convention is OpenEXR's, as UsdLux's DomeLight documents it: the first row is
latitude +pi/2 (+Y), the left edge is longitude +pi; longitude 0 points to +Z and +pi/2 to +X.
The other formats share its orientation: their image centre looks toward +Z with +Y up.

- ``mirroredBall``: an orthographic photograph of a mirror sphere taken from +Z (image right =
  +X, up = +Y). The centre reflects +Z, the rim -Z; a direction at angle theta from +Z lies at
  radius sin(theta / 2) of the ball.
- ``angular``: the same layout with the radius linear in the angle, theta / pi (Debevec's
  light-probe images).
- ``cubeMapVerticalCross``: six square faces, 3 wide and 4 high, the net of the cube seen from
  inside, unfolded around the +Z face in the middle like the centre of the lat-long: middle
  row +X, +Z, -X; +Y above +Z; -Y below it, and -Z below -Y (upside down as the strip goes on).

Everything is vectorized over pixels; directions are unit vectors in the last axis."""

from __future__ import annotations

from functools import cache

import numpy as np

LATLONG = "latlong"
MIRRORED_BALL = "mirroredBall"
ANGULAR = "angular"
VERTICAL_CROSS = "cubeMapVerticalCross"
AUTOMATIC = "automatic"
FORMATS = (AUTOMATIC, LATLONG, MIRRORED_BALL, ANGULAR, VERTICAL_CROSS)

# cubeMapVerticalCross: (column, row) of each face in the 3 x 4 grid, and the face's frame as
# (forward, right, down) so that a face pixel at (s, t) in [-1, 1]^2 (s to the right, t down)
# looks along forward + s right + t down.
CROSS_FACES = {
    "+Y": ((1, 0), ((0, 1, 0), (-1, 0, 0), (0, 0, 1))),
    "+X": ((0, 1), ((1, 0, 0), (0, 0, 1), (0, -1, 0))),
    "+Z": ((1, 1), ((0, 0, 1), (-1, 0, 0), (0, -1, 0))),
    "-X": ((2, 1), ((-1, 0, 0), (0, 0, -1), (0, -1, 0))),
    "-Y": ((1, 2), ((0, -1, 0), (-1, 0, 0), (0, 0, -1))),
    "-Z": ((1, 3), ((0, 0, -1), (-1, 0, 0), (0, 1, 0))),
}


# -- the lat-long parameterization -------------------------------------------------------------

def latlong_directions(width: int, height: int) -> np.ndarray:
    """(H, W, 3) directions through the pixel centres of a width x height lat-long."""
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    return latlong_direction(u[None, :], v[:, None])


def latlong_direction(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Directions at image coordinates u (0: left edge) and v (0: top edge) in [0, 1]."""
    longitude = np.pi * (1.0 - 2.0 * u)
    latitude = np.pi * (0.5 - v)
    cos_lat = np.cos(latitude)
    return np.stack(np.broadcast_arrays(np.sin(longitude) * cos_lat, np.sin(latitude),
                                        np.cos(longitude) * cos_lat), axis=-1)


def direction_to_latlong(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Image coordinates (u, v) in [0, 1] of unit directions (inverse of latlong_direction)."""
    longitude = np.arctan2(d[..., 0], d[..., 2])
    latitude = np.arcsin(np.clip(d[..., 1], -1.0, 1.0))
    return 0.5 * (1.0 - longitude / np.pi), 0.5 - latitude / np.pi


def texel_solid_angles(width: int, height: int) -> np.ndarray:
    """(H, 1) solid angle of each lat-long row's texels (exact: the band's area / width)."""
    edges = np.pi * (0.5 - np.arange(height + 1) / height)
    return ((np.sin(edges[:-1]) - np.sin(edges[1:])) * (2.0 * np.pi / width))[:, None]


# -- sampling ----------------------------------------------------------------------------------

def bilinear(image: np.ndarray, x: np.ndarray, y: np.ndarray, wrap_x: bool = False) -> np.ndarray:
    """Bilinear samples of an (H, W, C) image at continuous pixel coordinates (x, y) (pixel
    centres at k + 0.5); x wraps around (lat-long longitude) or clamps, y clamps."""
    h, w = image.shape[:2]
    fx, fy = x - 0.5, np.clip(y - 0.5, 0.0, h - 1.0)
    if not wrap_x:
        fx = np.clip(fx, 0.0, w - 1.0)
    x0, y0 = np.floor(fx).astype(np.int64), np.floor(fy).astype(np.int64)
    ax, ay = (fx - x0)[..., None], (fy - y0)[..., None]
    y1 = np.minimum(y0 + 1, h - 1)
    if wrap_x:
        x0, x1 = x0 % w, (x0 + 1) % w
    else:
        x1 = np.minimum(x0 + 1, w - 1)
    top = image[y0, x0] * (1.0 - ax) + image[y0, x1] * ax
    bottom = image[y1, x0] * (1.0 - ax) + image[y1, x1] * ax
    return top * (1.0 - ay) + bottom * ay


def sample_latlong(image: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Radiance of a lat-long image along directions d (bilinear, longitude wraps)."""
    u, v = direction_to_latlong(d)
    h, w = image.shape[:2]
    return bilinear(image, u * w, v * h, wrap_x=True)


# -- formats -----------------------------------------------------------------------------------

def automatic_format(width: int, height: int) -> str | None:
    """The layout ``automatic`` reads from the image's shape: 2:1 lat-long, 3:4 vertical cross,
    1:1 angular (light probes are shared as angular maps; a mirror-ball photograph must say
    mirroredBall). None when the shape is none of these."""
    if abs(width - 2 * height) <= 1:
        return LATLONG
    if width * 4 == height * 3:
        return VERTICAL_CROSS
    if width == height:
        return ANGULAR
    return None


def shape_problem(fmt: str, width: int, height: int) -> str | None:
    """Why an image of this size cannot hold ``fmt`` (None: it can)."""
    if fmt == VERTICAL_CROSS and width * 4 != height * 3:
        return f"a vertical cross is 3 faces wide and 4 high, the image is {width}x{height}"
    return None


def latlong_size(fmt: str, width: int, height: int) -> tuple[int, int]:
    """The lat-long resolution a ``fmt`` image of width x height converts to: the same
    sampling density at the image centre."""
    if fmt == LATLONG:
        return width, height
    if fmt == VERTICAL_CROSS:
        face = width // 3
        return 4 * face, 2 * face
    side = min(width, height)  # the ball's diameter
    return 2 * side, side


def to_latlong(image: np.ndarray, fmt: str) -> np.ndarray:
    """An (H, W, C) image in layout ``fmt`` resampled (bilinear) to the lat-long convention."""
    if fmt == LATLONG:
        return image
    h, w = image.shape[:2]
    out_w, out_h = latlong_size(fmt, w, h)
    d = latlong_directions(out_w, out_h)
    if fmt in (MIRRORED_BALL, ANGULAR):
        x, y = ball_coordinates(d, fmt)  # unit disc, y up
        side = min(w, h)
        cx, cy = w / 2.0, h / 2.0
        return bilinear(image, cx + x * side / 2.0, cy - y * side / 2.0)
    if fmt == VERTICAL_CROSS:
        return _from_cross(image, d)
    raise ValueError(f"unknown environment format {fmt!r}")


def ball_coordinates(d: np.ndarray, fmt: str) -> tuple[np.ndarray, np.ndarray]:
    """Positions in the unit disc (x right, y up) of directions d in a mirror-ball or an
    angular map."""
    theta = np.arccos(np.clip(d[..., 2], -1.0, 1.0))
    radius = np.sin(theta / 2.0) if fmt == MIRRORED_BALL else theta / np.pi
    sideways = np.hypot(d[..., 0], d[..., 1])
    scale = np.where(sideways > 1e-12, radius / np.maximum(sideways, 1e-12), 0.0)
    return d[..., 0] * scale, d[..., 1] * scale


def _from_cross(image: np.ndarray, d: np.ndarray) -> np.ndarray:
    face = image.shape[1] // 3
    out = np.zeros(d.shape[:-1] + image.shape[2:], dtype=np.float64)
    major = np.argmax(np.abs(d), axis=-1)
    for (col, row), frame in CROSS_FACES.values():
        forward, right, down = (np.asarray(v, dtype=np.float64) for v in frame)
        axis = int(np.argmax(np.abs(forward)))
        mask = (major == axis) & (np.sign(d[..., axis]) == forward[axis])
        if not mask.any():
            continue
        dm = d[mask]
        depth = dm @ forward
        s, t = (dm @ right) / depth, (dm @ down) / depth
        # clamp inside the face so no sample bleeds into the next cell of the cross
        x = np.clip((s + 1.0) / 2.0 * face, 0.5, face - 0.5) + col * face
        y = np.clip((t + 1.0) / 2.0 * face, 0.5, face - 0.5) + row * face
        out[mask] = bilinear(image, x, y)
    return out


def rotate_latlong(image: np.ndarray, rotation: np.ndarray, width: int | None = None,
                   height: int | None = None) -> np.ndarray:
    """The environment ``image`` (lat-long in its own frame) seen in a frame where it is
    rotated by ``rotation`` (3 x 3, column vectors: d_frame = rotation @ d_image)."""
    h, w = image.shape[:2]
    width, height = width or w, height or h
    d = latlong_directions(width, height)
    return sample_latlong(image, d @ rotation)  # rows: rotation^T @ d per pixel


def srgb_to_linear(x: np.ndarray) -> np.ndarray:
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4)


def radiance_rgb(pixels: np.ndarray, eight_bit: bool) -> np.ndarray:
    """Linear RGB float32 from a decoded texture (grey is replicated, alpha dropped; 8-bit
    images are sRGB-encoded as UsdUVTexture's ``auto`` assumes). Non-finite texels become 0
    and negative ones are clamped to 0."""
    px = pixels.astype(np.float32)
    if eight_bit:
        px = srgb_to_linear(px / 255.0).astype(np.float32)
    channels = px.shape[-1]
    rgb = px[..., :3] if channels >= 3 else np.repeat(px[..., :1], 3, axis=-1)
    rgb = np.where(np.isfinite(rgb), rgb, 0.0)
    return np.ascontiguousarray(np.maximum(rgb, 0.0), dtype=np.float32)


def halve_latlong(image: np.ndarray) -> np.ndarray:
    """A lat-long at half the size each way, each texel the mean of 2 x 2 (an odd last row or
    column dropped)."""
    h, w = image.shape[0] // 2 * 2, image.shape[1] // 2 * 2
    return image[:h, :w].reshape(h // 2, 2, w // 2, 2, -1).mean(axis=(1, 3))


# -- irradiance (the clamped cosine's convolution, exact) ------------------------------------

IRRADIANCE_WIDTH = 128  # the radiance is reduced to this before the convolution (and the map is as wide)


def reduce_latlong(image: np.ndarray, width: int) -> np.ndarray:
    """The lat-long at ``width`` x ``width / 2``, each texel the solid-angle-weighted mean of
    the texels it covers, or a smaller map's texels repeated (float32; resampled bilinearly
    where the sizes do not divide)."""
    h, w = image.shape[:2]
    if w < width and width % w == 0 and h * (width // w) == width // 2:
        k = width // w  # a smaller map's texels repeated: the same radiance over the same bands
        return np.repeat(np.repeat(np.asarray(image, np.float32), k, axis=0), k, axis=1)
    f = max(1, w // width)
    if (w, h) != (f * width, f * (width // 2)):
        image = rotate_latlong(image, np.eye(3), f * width, f * (width // 2))
        h, w = image.shape[:2]
    if f == 1:
        return np.asarray(image, np.float32)
    weights = texel_solid_angles(w, h).astype(np.float32)  # (H, 1)
    total = (np.asarray(image, np.float32) * weights[..., None]).reshape(
        h // f, f, w // f, f, -1).sum(axis=(1, 3))
    area = weights.reshape(h // f, f).sum(axis=1) * f  # the f x f texels' solid angle
    return total / area[:, None, None]


def irradiance_latlong(latlong: np.ndarray, width: int = IRRADIANCE_WIDTH) -> np.ndarray:
    """(width / 2 + 1, width, C) irradiance E(n) = integral of L max(n.l, 0) dl of a lat-long
    radiance map: the map convolved with the clamped cosine exactly (no band limit, so a hard
    horizon does not ring as 9 SH coefficients do). Columns are the lat-long's (u = (j + 0.5) /
    width); rows i run from latitude +pi/2 to -pi/2 in equal steps, poles included, so that a
    bilinear lookup (sample_irradiance) is second-order accurate up to the poles.

    The radiance is first reduced to ``width`` (reduce_latlong); the cosine depends on the
    longitudes only through their difference, so each pair of rows is a circular convolution
    along the longitude, done by FFT: milliseconds for a 128 x 65 map."""
    source = reduce_latlong(latlong, width).astype(np.float64)
    h, w = source.shape[:2]
    radiance = source * texel_solid_angles(w, h)[..., None]  # L dl per texel
    spectrum = np.fft.rfft(radiance, axis=1).transpose(1, 0, 2)  # (w // 2 + 1, rows in, C)
    # per frequency: (rows out x rows in) @ (rows in x C)
    return np.fft.irfft(np.matmul(_cosine_spectrum(w), spectrum), n=w, axis=0).transpose(1, 0, 2)


@cache
def _cosine_spectrum(width: int) -> np.ndarray:
    """(width // 2 + 1, width / 2 + 1, width / 2) FFT along the longitude difference of
    max(n.l, 0) between the irradiance map's rows (poles included) and a lat-long's rows."""
    h = width // 2
    source_lat = np.pi * (0.5 - (np.arange(h) + 0.5) / h)
    lat = np.pi * (0.5 - np.arange(h + 1) / h)
    delta = 2.0 * np.pi * np.arange(width) / width  # longitude differences between columns
    cosine = (np.sin(lat)[:, None, None] * np.sin(source_lat)[None, :, None] +
              np.cos(lat)[:, None, None] * np.cos(source_lat)[None, :, None] * np.cos(delta))
    return np.fft.rfft(np.maximum(cosine, 0.0), axis=-1).transpose(2, 0, 1).copy()


def sample_irradiance(irradiance: np.ndarray, n: np.ndarray) -> np.ndarray:
    """E along unit normals n from an irradiance_latlong map (bilinear, as ibl.glsl reads it)."""
    u, v = direction_to_latlong(n)
    h, w = irradiance.shape[:2]
    return bilinear(irradiance, u * w, 0.5 + v * (h - 1), wrap_x=True)


# -- spherical harmonics (Ramamoorthi & Hanrahan 2001) -----------------------------------------

# normalization constants of the real SH basis (ibl.glsl uses the same numbers)
SH_Y0 = 0.28209479177
SH_Y1 = 0.48860251190
SH_Y2 = 1.09254843059
SH_Y20 = 0.31539156525
SH_Y22 = 0.54627421529
SH_BANDS = np.array([0, 1, 1, 1, 2, 2, 2, 2, 2])
# the clamped cosine's convolution weights per band: pi, 2 pi / 3, pi / 4
SH_COSINE = np.array([np.pi, 2.0 * np.pi / 3.0, np.pi / 4.0])[SH_BANDS]


def sh9_basis(d: np.ndarray) -> np.ndarray:
    """(..., 9) real spherical harmonics up to band 2 at unit directions d (world axes)."""
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    return np.stack([
        np.full_like(x, SH_Y0),
        SH_Y1 * y, SH_Y1 * z, SH_Y1 * x,
        SH_Y2 * x * y, SH_Y2 * y * z, SH_Y20 * (3.0 * z * z - 1.0),
        SH_Y2 * x * z, SH_Y22 * (x * x - y * y),
    ], axis=-1)


def sh9_project(latlong: np.ndarray, rows_per_chunk: int = 64) -> np.ndarray:
    """(9, C) SH coefficients of a lat-long radiance map: the integral of L Y over the sphere,
    each texel weighted by its exact solid angle (in row chunks to bound memory)."""
    h, w = latlong.shape[:2]
    weights = texel_solid_angles(w, h)
    out = np.zeros((9, latlong.shape[-1]), dtype=np.float64)
    for top in range(0, h, rows_per_chunk):
        rows = slice(top, min(h, top + rows_per_chunk))
        v = (np.arange(rows.start, rows.stop) + 0.5) / h
        d = latlong_direction(((np.arange(w) + 0.5) / w)[None, :], v[:, None])
        basis = sh9_basis(d) * weights[rows][..., None]  # (r, W, 9)
        out += np.einsum("rwk,rwc->kc", basis, latlong[rows].astype(np.float64))
    return out


def sh9_irradiance(coefficients: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Irradiance E(n) from radiance SH coefficients (9, C) at unit normals n (..., 3)."""
    return sh9_basis(n) @ (coefficients * SH_COSINE[:, None])


def sh9_rotation(rotation: np.ndarray) -> np.ndarray:
    """(9, 9) matrix taking the SH coefficients of an environment to those of the same
    environment rotated by ``rotation`` (3 x 3 orthogonal, d' = rotation @ d). Each band is
    closed under rotation, so the matrix is solved exactly from the basis at a few directions:
    Y(rotation^T d) = M Y(d)."""
    golden = np.pi * (3.0 - np.sqrt(5.0))  # a spread of directions, well conditioned
    k = np.arange(32)
    z = 1.0 - (2.0 * k + 1.0) / 32.0
    r = np.sqrt(1.0 - z * z)
    d = np.stack([r * np.cos(golden * k), r * np.sin(golden * k), z], axis=-1)
    before = sh9_basis(d)  # (32, 9)
    after = sh9_basis(d @ rotation)  # Y(rotation^T d)
    # coefficients c' with sum c'_i Y_i(d) = sum c_i Y_i(rotation^T d): c' = M c
    solution, *_ = np.linalg.lstsq(before, after, rcond=None)
    return solution
