"""IESNA LM-63 photometric files (shaping:ies:file) read with numpy and resampled onto the
regular grid that the lighting shaders sample (docs/lights.md, "IES profiles").

Type C photometry (the kind nearly every luminaire file uses) is read with all of the
standard's symmetries: one horizontal angle (rotationally symmetric), 0-90 (quadrant),
0-180 (bilateral), 90-270 and 0-360, over vertical angles 0-90, 90-180 or 0-180. The vertical
angle is measured from the light's primary axis (local -Z, the nadir of a down light), the
horizontal angle from local +X towards +Y. Types A and B (automotive, floodlights) are not
read: they raise IesError like any other unreadable file."""

from __future__ import annotations

import math
import os
import stat
from dataclasses import dataclass

import numpy as np

# Texture grid of every profile: vertical angle 0..pi (rows), horizontal 0..2 pi (columns).
THETA_SAMPLES = 181  # 1 degree steps, the profiles' own resolution or finer
PHI_SAMPLES = 72  # 5 degrees: horizontal variation is smooth in real luminaires


class IesError(ValueError):
    """An IES file that cannot be read; the message says why."""


@dataclass
class IesProfile:
    path: str
    vertical: np.ndarray  # degrees, ascending
    horizontal: np.ndarray  # degrees, ascending, covering 0..360 after symmetry
    candela: np.ndarray  # (len(horizontal), len(vertical)), multiplier and ballast applied
    grid: np.ndarray  # (THETA_SAMPLES, PHI_SAMPLES) float32, candela on the texture's grid

    @property
    def peak(self) -> float:
        return float(self.candela.max())

    @property
    def power(self) -> float:
        """Mean intensity over the solid angle the profile covers (4 pi when its vertical angles
        span more than a hemisphere, else 2 pi): what shaping:ies:normalize divides by, as
        OpenUSD's reference renderer (hdEmbree), Karma and RenderMan do."""
        theta = np.radians(self.vertical)
        phi = np.radians(self.horizontal)
        mid = 0.25 * (self.candela[1:, 1:] + self.candela[1:, :-1] + self.candela[:-1, 1:]
                      + self.candela[:-1, :-1])
        # solid angle of each patch: dphi (cos t0 - cos t1)
        patch = np.diff(phi)[:, None] * (np.cos(theta[:-1]) - np.cos(theta[1:]))[None, :]
        sphere = (self.vertical.max() - self.vertical.min()) > 90.0 + 1e-3
        return float((mid * patch).sum() / (math.pi * (4.0 if sphere else 2.0)))


def _numbers(text: str, path: str) -> list[float]:
    try:
        return [float(t) for t in text.replace(",", " ").split()]
    except ValueError as exc:
        raise IesError(f"{path}: not a number in the photometric data ({exc})") from None


def parse_ies(text: str, path: str = "<ies>") -> IesProfile:
    lines = text.splitlines()
    tilt = next((i for i, line in enumerate(lines) if line.strip().upper().startswith("TILT")), None)
    if tilt is None:
        raise IesError(f"{path}: no TILT= line (not an IESNA LM-63 file)")
    rest = "\n".join(lines[tilt + 1:])
    values = _numbers(rest, path)
    if lines[tilt].strip().upper().replace(" ", "") == "TILT=INCLUDE":
        if len(values) < 2:
            raise IesError(f"{path}: truncated TILT=INCLUDE block")
        count = int(values[1])
        values = values[2 + 2 * count:]  # lamp-to-luminaire geometry, count, angles, factors
    if len(values) < 13:
        raise IesError(f"{path}: truncated header (13 numbers expected after TILT)")
    multiplier, n_v, n_h, ptype = values[2], int(values[3]), int(values[4]), int(values[5])
    ballast = values[10] * values[11]
    if ptype != 1:
        raise IesError(f"{path}: photometric type {ptype} ({'A' if ptype == 3 else 'B'}) is not "
                       "supported, only type C")
    data = values[13:]
    if n_v < 1 or n_h < 1 or len(data) < n_v + n_h + n_v * n_h:
        raise IesError(f"{path}: expected {n_v} vertical and {n_h} horizontal angles and "
                       f"{n_v * n_h} candela values, got {len(data)} numbers")
    vertical = np.asarray(data[:n_v])
    horizontal = np.asarray(data[n_v:n_v + n_h])
    candela = np.asarray(data[n_v + n_h:n_v + n_h + n_v * n_h]).reshape(n_h, n_v)
    candela = candela * multiplier * ballast
    if np.any(np.diff(vertical) <= 0) or np.any(np.diff(horizontal) < 0):
        raise IesError(f"{path}: angles are not ascending")
    if not np.all(np.isfinite(candela)) or candela.min() < 0:
        raise IesError(f"{path}: candela values must be finite and non-negative")
    horizontal, candela = _full_circle(horizontal, candela, path)
    return IesProfile(path, vertical, horizontal, candela, _resample(vertical, horizontal, candela))


MAX_IES_BYTES = 4 << 20  # real profiles are a few kilobytes; the largest some hundreds


def read_ies(path: str) -> IesProfile:
    """A regular file of at most MAX_IES_BYTES, opened without blocking: a FIFO or a device
    would never end (and SIGTERM could not stop the read)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as exc:
        raise IesError(f"{path}: {exc.strerror or exc}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            mode = info.st_mode  # as texture_files.not_regular names them
            kind = ("a folder" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode) else
                    "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "a socket")
            raise IesError(f"{path}: not a regular file ({kind})")
        if info.st_size > MAX_IES_BYTES:
            raise IesError(f"{path}: {info.st_size:,} bytes, more than the {MAX_IES_BYTES >> 20} "
                           "MiB an IES profile may have")
        chunks = []  # a read may return less than asked for
        while chunk := os.read(fd, MAX_IES_BYTES + 1 - sum(map(len, chunks))):
            chunks.append(chunk)
        data = b"".join(chunks)
    except OSError as exc:
        raise IesError(f"{path}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    return parse_ies(data.decode("latin-1"), path)


def _full_circle(h: np.ndarray, c: np.ndarray, path: str) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal angles unfolded by the type C symmetries to cover 0..360."""
    if len(h) == 1:  # rotationally symmetric
        return np.array([0.0, 360.0]), np.concatenate([c, c])
    if h[0] == 90.0 and h[-1] == 270.0:
        h = h - 90.0  # 90-270: the same half turned to 0-180
    if h[0] != 0.0:
        raise IesError(f"{path}: horizontal angles must start at 0 or 90 degrees (got {h[0]:g})")
    if h[-1] == 90.0:  # one quadrant: mirror to 0-180
        h = np.concatenate([h, 180.0 - h[-2::-1]])
        c = np.concatenate([c, c[-2::-1]])
    if h[-1] == 180.0:  # bilateral: mirror to 0-360
        h = np.concatenate([h, 360.0 - h[-2::-1]])
        c = np.concatenate([c, c[-2::-1]])
    if h[-1] != 360.0:
        raise IesError(f"{path}: horizontal angles end at {h[-1]:g}, not 0, 90, 180 or 360 degrees")
    return h, c


def _resample(vertical: np.ndarray, horizontal: np.ndarray, candela: np.ndarray) -> np.ndarray:
    """Bilinear resampling onto THETA_SAMPLES x PHI_SAMPLES; zero outside the vertical range."""
    theta = np.linspace(0.0, 180.0, THETA_SAMPLES)
    phi = np.arange(PHI_SAMPLES) * 360.0 / PHI_SAMPLES
    # along the horizontal angles first, then the vertical ones
    per_phi = np.stack([np.interp(phi, horizontal, candela[:, j]) for j in range(len(vertical))], 1)
    grid = np.stack([np.interp(theta, vertical, per_phi[i], left=0.0, right=0.0)
                     for i in range(PHI_SAMPLES)], 1)
    if len(vertical) == 1:
        grid = np.where(np.abs(theta - vertical[0])[:, None] < 1e-6, candela[0, 0], 0.0) * \
            np.ones((1, PHI_SAMPLES))
    return grid.astype(np.float32)
