"""Exact uint32 channels in an EXR that mixes pixel types (a multi-layer file with IDs beside
half and float layers).

OpenImageIO writes per-channel types (``ImageSpec.channelformats``), but its Python binding
takes one buffer type, and from a float buffer it converts every channel through float: a
uint32 above 2**24 loses its low bits. Half and float channels come through a float buffer
exactly, so the file is written by OpenImageIO as usual (its header, metadata and layout are
OpenImageIO's), and then the uint32 channels' bytes are put into its scanline chunks here.

Only what OpenImageIO writes is handled: a single-part scanline file compressed with none,
zips or zip (the writer picks zip for such files when another compression is asked for).
The layout is OpenEXR's: a chunk holds 1 (none, zips) or 16 (zip) scanlines; inside it, line
by line, each channel's pixels in the header's (alphabetical) channel order, little-endian.
zip and zips store zlib data of the bytes split into even and odd halves and delta-coded,
or the raw bytes where that is not smaller."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from usdrender.errors import InputError

MAGIC = b"\x76\x2f\x31\x01"
TYPE_BYTES = {0: 4, 1: 2, 2: 4}  # OpenEXR pixel types: UINT, HALF, FLOAT
LINES_PER_CHUNK = {0: 1, 2: 1, 3: 16}  # NONE, ZIPS, ZIP
PATCHABLE = ("none", "zips", "zip")


def _header(data: bytes) -> tuple[dict[str, tuple[str, bytes]], int]:
    """The header's attributes (name -> (type, value)) and the offset of the offset table."""
    if data[:4] != MAGIC:
        raise ValueError("not an OpenEXR file")
    flags = struct.unpack_from("<I", data, 4)[0]
    if flags & 0x1A00:  # tiled, deep or multi-part (long names read the same)
        raise ValueError(f"unsupported OpenEXR layout (flags {flags:#x})")
    attrs, pos = {}, 8
    while data[pos] != 0:
        name_end = data.index(b"\0", pos)
        type_end = data.index(b"\0", name_end + 1)
        size = struct.unpack_from("<i", data, type_end + 1)[0]
        start = type_end + 5
        attrs[data[pos:name_end].decode()] = (data[name_end + 1:type_end].decode(), data[start:start + size])
        pos = start + size
    return attrs, pos + 1


def _channels(value: bytes) -> list[tuple[str, int]]:
    out, pos = [], 0
    while value[pos] != 0:
        end = value.index(b"\0", pos)
        pixel_type = struct.unpack_from("<i", value, end + 1)[0]
        out.append((value[pos:end].decode(), pixel_type))
        pos = end + 17  # type, pLinear + 3 reserved bytes, xSampling, ySampling
    return out


def _unpack(raw: bytes, expected: int) -> bytearray:
    if len(raw) == expected:  # stored uncompressed: zlib did not make it smaller
        return bytearray(raw)
    t = _undelta(np.frombuffer(zlib.decompress(raw), np.uint8))
    half = (len(t) + 1) // 2
    out = np.empty(len(t), np.uint8)
    out[0::2], out[1::2] = t[:half], t[half:]
    return bytearray(out.tobytes())


def _undelta(t: np.ndarray) -> np.ndarray:
    """t[i] = t[i-1] + d[i] - 128 (mod 256), t[0] = d[0]."""
    d = t.astype(np.int64) - 128
    d[0] = t[0]
    return (np.cumsum(d) & 0xFF).astype(np.uint8)


def _pack(block: bytes) -> bytes:
    data = np.frombuffer(block, np.uint8)
    t = np.concatenate([data[0::2], data[1::2]])
    d = np.empty_like(t)
    d[0] = t[0]
    d[1:] = ((t[1:].astype(np.int16) - t[:-1].astype(np.int16) + 128) & 0xFF).astype(np.uint8)
    packed = zlib.compress(d.tobytes(), 4)
    return packed if len(packed) < len(block) else block


def put_uint_channels(path: Path, values: dict[str, np.ndarray]) -> None:
    """Write ``values`` (channel name -> H x W uint32) into the uint channels of the EXR at
    ``path``, which OpenImageIO wrote with those channels' type UINT."""
    data = path.read_bytes()
    try:
        attrs, table_at = _header(data)
        channels = _channels(attrs["channels"][1])
        compression = attrs["compression"][1][0]
        x0, y0, x1, y1 = struct.unpack("<4i", attrs["dataWindow"][1])
    except (ValueError, KeyError, IndexError, struct.error) as exc:
        raise InputError(f"{path}: cannot place the integer channels ({exc})") from None
    if compression not in LINES_PER_CHUNK:
        raise InputError(f"{path}: cannot place the integer channels in compression {compression}")
    width, height = x1 - x0 + 1, y1 - y0 + 1
    lines = LINES_PER_CHUNK[compression]
    line_bytes = sum(width * TYPE_BYTES[t] for _, t in channels)
    where, offset = {}, 0  # a channel's byte offset inside one scanline
    for name, pixel_type in channels:
        where[name] = offset
        offset += width * TYPE_BYTES[pixel_type]
    types = dict(channels)
    for name in values:
        if types.get(name) != 0:
            raise InputError(f"{path}: channel {name} is not a uint channel of the file")
    count = -(-height // lines)
    offsets = struct.unpack_from(f"<{count}Q", data, table_at)
    chunks = []
    for at in offsets:
        y, size = struct.unpack_from("<ii", data, at)
        n = min(lines, y1 + 1 - y)
        raw = data[at + 8:at + 8 + size]
        block = bytearray(raw) if compression == 0 else _unpack(raw, n * line_bytes)
        row0 = y - y0
        for name, image in values.items():
            rows = np.ascontiguousarray(image[row0:row0 + n], dtype="<u4")
            for k in range(n):
                start = k * line_bytes + where[name]
                block[start:start + width * 4] = rows[k].tobytes()
        packed = bytes(block) if compression == 0 else _pack(bytes(block))
        chunks.append(struct.pack("<ii", y, len(packed)) + packed)
    head = data[:table_at]
    position = table_at + 8 * count
    table = []
    for chunk in chunks:
        table.append(position)
        position += len(chunk)
    path.write_bytes(head + struct.pack(f"<{count}Q", *table) + b"".join(chunks))
