"""Lat-long environment images written from the UsdLux convention as GUIDE.md section 8 and
the UsdLux docs state it, independently of usdrender's own converter."""

import math

import numpy as np


def guide_direction(u, v):
    """Direction of lat-long image coordinates (u, v) in [0, 1]: row 0 latitude +pi/2 (+Y),
    left edge longitude +pi, longitude 0 along +Z and +pi/2 along +X."""
    lon = math.pi - 2.0 * math.pi * np.asarray(u, float)
    lat = math.pi / 2.0 - math.pi * np.asarray(v, float)
    x = np.cos(lat) * np.sin(lon)
    z = np.cos(lat) * np.cos(lon)
    return np.stack(np.broadcast_arrays(x, np.sin(lat), z), axis=-1)


def guide_latlong(width, height, f):
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    return f(guide_direction(u[None, :], v[:, None]))


def smooth_colour(d):
    """A radiance that tells every axis and sign apart, smooth enough for bilinear sampling."""
    return np.stack([1.0 + 0.8 * d[..., 0], 1.0 + 0.6 * d[..., 1] + 0.3 * d[..., 0] * d[..., 2],
                     1.0 + 0.7 * d[..., 2]], axis=-1)
