"""Texture images read with OpenImageIO, once per file per run (8/16-bit, half, float; grey,
grey+alpha, RGB, RGBA; PNG/JPEG/TIFF/EXR/...), including files inside .usdz packages.

A stage may name anything: only regular files are opened (a FIFO or a device would block for
ever), and a file's size is read from its header before any pixel, so a small file declaring
20,000 x 20,000 texels is read reduced to the limit (docs/security.md, Limits)."""

from __future__ import annotations

import atexit
import contextlib
import math
import os
import re
import shutil
import socket
import stat
import tempfile
import zipfile
from dataclasses import dataclass

import numpy as np
import OpenImageIO as oiio

from usdrender import log
from usdrender.errors import InputError

LIMIT_VARIABLE = "USDRENDER_MAX_TEXTURE_SIZE"
DEFAULT_MAX_TEXTURE_SIZE = 16384  # texels a side: 1 GiB as 8-bit RGBA, GL's common maximum
_REDUCE_CHUNK_BYTES = 16 << 20  # rows read at a time while reducing a texture over the limit


def max_texture_size() -> int:
    """Texels a side a texture may have: $USDRENDER_MAX_TEXTURE_SIZE, else 16384."""
    raw = os.environ.get(LIMIT_VARIABLE, "").strip()
    if not raw:
        return DEFAULT_MAX_TEXTURE_SIZE
    try:
        value = int(raw)
    except ValueError:
        value = 0
    if value < 1:
        raise InputError(f"{LIMIT_VARIABLE}={raw!r}: expected a whole number of texels a side, 1 "
                         "or more")
    return value


def not_regular(path: str) -> str | None:
    """Why ``path`` is no file to read (a FIFO or a device would block or never end), or None.
    Symbolic links are followed: it is what they lead to that is read."""
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        return f"cannot read it ({exc.strerror})"
    if stat.S_ISREG(mode):
        return None
    kind = ("a folder" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode) else
            "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else
            "a socket" if stat.S_ISSOCK(mode) else "not a file")
    return f"not a regular file ({kind})"


def _reduced(inp, spec, channels: int, limit: int, eight_bit: bool) -> np.ndarray:
    """The image shrunk by a whole factor to at most ``limit`` texels a side, averaging
    factor x factor boxes while reading a few rows at a time: the full image is never held."""
    factor = math.ceil(max(spec.width, spec.height) / limit)
    out_w, out_h = math.ceil(spec.width / factor), math.ceil(spec.height / factor)
    texel = 1 if eight_bit else 4
    rows_per_read = factor * max(1, _REDUCE_CHUNK_BYTES // (spec.width * channels * texel * factor))
    out = np.empty((out_h, out_w, channels), np.uint8 if eight_bit else np.float32)
    for y in range(0, spec.height, rows_per_read):
        y_end = min(y + rows_per_read, spec.height)
        rows = inp.read_scanlines(0, 0, spec.y + y, spec.y + y_end, spec.z, 0, channels,
                                  "uint8" if eight_bit else "float")
        if rows is None:
            raise OSError(oiio.geterror())
        rows = np.asarray(rows).reshape(y_end - y, spec.width, channels)
        boxes = math.ceil((y_end - y) / factor)
        # the last row and column of boxes repeat the edge
        pad_y, pad_x = boxes * factor - (y_end - y), out_w * factor - spec.width
        if pad_y or pad_x:
            rows = np.pad(rows, ((0, pad_y), (0, pad_x), (0, 0)), mode="edge")
        mean = _box_sum(rows, factor) / float(factor * factor)
        out[y // factor:y // factor + boxes] = np.round(mean) if eight_bit else mean
    return out


def _box_sum(rows: np.ndarray, factor: int) -> np.ndarray:
    """(B * factor, W * factor, C) -> (B, W, C) float32 sums of factor x factor boxes."""
    if factor <= 4:  # a few strided adds: numpy's reductions over short axes are slow
        acc = np.zeros((rows.shape[0] // factor, rows.shape[1] // factor, rows.shape[2]), np.float32)
        for i in range(factor):
            for j in range(factor):
                acc += rows[i::factor, j::factor]
        return acc
    by_row = np.add.reduceat(rows, np.arange(0, rows.shape[0], factor), axis=0, dtype=np.float32)
    return np.add.reduceat(by_row, np.arange(0, rows.shape[1], factor), axis=1)


MAX_UNPACKED_BYTES = 1 << 30  # a compressed package entry may unpack to this much at most
_PRIVATE_PATTERN = re.compile(r"usdrender-(?P<pid>\d+)@(?P<host>.+)-[a-z0-9_]+")
_private: tuple[int, str] | None = None  # (pid, folder): a forked worker makes its own


def private_folder() -> str:
    """This process's folder for files copied out of packages, in $TMPDIR, named
    usdrender-PID@HOST-XXXXXXXX so a later start can tell a dead process's leftovers
    (remove_stale_folders); removed when the process exits."""
    global _private
    if _private is None or _private[0] != os.getpid() or not os.path.isdir(_private[1]):
        folder = tempfile.mkdtemp(prefix=f"usdrender-{os.getpid()}@{socket.gethostname()}-")
        _private = (os.getpid(), folder)
        atexit.register(shutil.rmtree, folder, True)
    return _private[1]


def remove_stale_folders() -> list[str]:
    """Remove the private folders that processes of this host and user left behind when they
    were killed (kill -9 runs no exit handler); others' and live processes' are left alone."""
    host, removed = socket.gethostname(), []
    try:
        entries = list(os.scandir(tempfile.gettempdir()))
    except OSError:
        return removed
    for entry in entries:
        m = _PRIVATE_PATTERN.fullmatch(entry.name)
        if not m or m["host"] != host or int(m["pid"]) == os.getpid() or _alive(int(m["pid"])):
            continue
        try:
            if not entry.is_dir(follow_symlinks=False) or entry.stat(
                    follow_symlinks=False).st_uid != os.getuid():
                continue
            shutil.rmtree(entry.path)
        except OSError:
            continue
        removed.append(entry.path)
    if removed:
        log.detail(f"removed {len(removed)} texture folder(s) left by killed renders: "
                   f"{', '.join(removed[:3])}")
    return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def _unpack(package: str, entry: str, out) -> str | None:
    """Copy ``entry`` of a .usdz (a zip; ``entry`` may name a file inside a nested package,
    inner.usdz[tex.png]) into ``out``; the reason it cannot be, naming package and entry.
    USD writes entries stored; a deflated one (other zip tools) is read too, up to
    MAX_UNPACKED_BYTES, so a small entry cannot fill the disk."""
    outer = package
    try:
        with contextlib.ExitStack() as stack:
            archive = stack.enter_context(zipfile.ZipFile(package))
            while True:
                inner, rest = _split_entry(entry)
                try:
                    info = archive.getinfo(inner)
                except KeyError:
                    return f"{package} has no entry {inner}"
                source = stack.enter_context(archive.open(info))
                if rest is None:
                    break
                archive = stack.enter_context(zipfile.ZipFile(source))  # a nested package
                package, entry = f"{package}[{inner}]", rest
            copied = 0
            while chunk := source.read(1 << 20):
                copied += len(chunk)
                if copied > MAX_UNPACKED_BYTES and info.compress_type != zipfile.ZIP_STORED:
                    return (f"{package}[{inner}] unpacks to more than {MAX_UNPACKED_BYTES >> 30} "
                            "GiB")
                out.write(chunk)
    except (OSError, zipfile.BadZipFile, NotImplementedError, RuntimeError, EOFError) as exc:
        return f"cannot read it from {outer} ({' '.join(str(exc).split())[:120]})"
    return None


def _split_entry(entry: str) -> tuple[str, str | None]:
    """'inner.usdz[tex.png]' -> ('inner.usdz', 'tex.png'); 'tex.png' -> ('tex.png', None)."""
    if entry.endswith("]") and "[" in entry:
        head, _, rest = entry.partition("[")
        return head, rest[:-1]
    return entry, None


@dataclass
class TextureImage:
    path: str
    pixels: np.ndarray  # H x W x C, top row first; uint8 for 8-bit files, else float32;
    #                     for UDIM sets L x H x W x C float32, one layer per tile
    eight_bit: bool
    wrap: tuple[str | None, str | None]  # from file metadata ("periodic", "clamp", "black", ...)
    tiles: tuple[int, ...] = ()  # UDIM tile numbers (1001, 1002, ...) of the layers

    @property
    def channels(self) -> int:
        return int(self.pixels.shape[-1])


class TextureFiles:
    """Cache of decoded texture files; a failed read is remembered with its reason. ``colour``
    converts textures into the working space (usdrender.scene.texture_colour); the built-in
    OCIO config (or $OCIO) and linear Rec.709 when not given."""

    _cleaned = False  # dead processes' private folders are removed once per process

    def __init__(self, colour=None):
        if not TextureFiles._cleaned:
            TextureFiles._cleaned = True
            remove_stale_folders()
        self._images: dict[str, TextureImage | str] = {}
        self._converted: dict[tuple[str, str, tuple], TextureImage] = {}
        self._tmp: list[str] = []
        self._colour = colour

    @property
    def colour(self):
        if self._colour is None:
            from usdrender.scene.texture_colour import TextureColour

            self._colour = TextureColour()
        return self._colour

    def use_colour(self, colour) -> None:
        """Convert into ``colour``'s working space from now on (a session's renders may use
        other configs or working spaces; decoded files are kept, conversions are per space)."""
        self._colour = colour

    def converted(self, path: str, source: str) -> TextureImage | str:
        """The image converted from OCIO colour space ``source`` into the working space, as
        float32 (for UDIM sets every layer), decoded once per file and space."""
        key = (path, source, self.colour.key)
        if key not in self._converted:
            image = self.get(path)
            if isinstance(image, str):
                return image
            pixels = image.pixels.astype(np.float32) / (255.0 if image.eight_bit and not image.tiles
                                                       else 1.0)
            self._converted[key] = TextureImage(image.path, self.colour.convert(pixels, source),
                                                False, image.wrap, image.tiles)
        return self._converted[key]

    def get(self, path: str) -> TextureImage | str:
        """The image, or a one-line reason it could not be read."""
        if path not in self._images:
            self._images[path] = self._read(path)
        return self._images[path]

    def _local(self, path: str) -> tuple[str, str | None]:
        """A readable file for ``path`` and None, or the path and why it cannot be read; a
        file inside a package (a.usdz[tex.png], nested ones too) is copied out into this
        process's private folder (private_folder())."""
        if "[" not in path or os.path.exists(path):
            return path, None
        from pxr import Ar

        package, entry = Ar.SplitPackageRelativePathOuter(path)
        if not package or not os.path.isfile(package):  # brackets in a plain file's name
            return path, None
        fd, tmp = tempfile.mkstemp(suffix=os.path.splitext(path.rstrip("]"))[1],
                                   dir=private_folder())
        self._tmp.append(tmp)
        with os.fdopen(fd, "wb") as out:
            problem = _unpack(package, entry, out)
        return (path, problem) if problem else (tmp, None)

    def _read(self, path: str, limit: int | None = None) -> TextureImage | str:
        """``limit``: texels a side (a UDIM set's tiles share the budget of one texture)."""
        if "<UDIM>" in path:
            return self._read_udim(path)
        local, problem = self._local(path)
        if problem:
            return problem
        if not os.path.exists(local):
            return "no such file"
        problem = not_regular(local)
        if problem:
            return problem
        inp = oiio.ImageInput.open(local)
        if inp is None:
            return f"cannot read it ({' '.join(oiio.geterror().split())[:120]})"
        try:
            return self._decode(path, inp, max_texture_size() if limit is None else limit)
        finally:
            inp.close()

    def _decode(self, path: str, inp, limit: int) -> TextureImage | str:
        """The pixels of an open file, its size checked from the header before any is read:
        a file over ``limit`` texels a side is read from a MIP level that fits, else reduced
        while it is read, with a warning; only the first four channels are read."""
        spec = inp.spec()
        if spec.depth > 1:
            return f"a volume image ({spec.width}x{spec.height}x{spec.depth}) is not a texture"
        if spec.width < 1 or spec.height < 1 or spec.nchannels < 1:
            return "it holds no pixels"
        eight_bit = spec.format == oiio.UINT8
        fmt = "uint8" if eight_bit else "float"
        channels = min(spec.nchannels, 4)
        wrap = str(spec.getattribute("wrapmodes") or "")
        modes = tuple((wrap.split(",") + [None, None])[:2] if wrap else [None, None])
        level, size = 0, (spec.width, spec.height)
        while max(size) > limit and inp.seek_subimage(0, level + 1):  # a smaller MIP level
            level += 1
            size = (inp.spec().width, inp.spec().height)
        if max(size) > limit:
            inp.seek_subimage(0, 0)
            try:
                pixels = _reduced(inp, spec, channels, limit, eight_bit)
            except OSError as exc:
                return f"cannot decode it ({' '.join(str(exc).split())[:120]})"
        else:
            pixels = inp.read_image(0, level, 0, channels, fmt)
        if pixels is None:
            return "cannot decode it"
        pixels = np.asarray(pixels)
        if pixels.ndim == 2:
            pixels = pixels[..., None]
        if (spec.width, spec.height) != (pixels.shape[1], pixels.shape[0]):
            log.warn(f"texture {path}: {spec.width}x{spec.height} texels, more than the {limit} a "
                     f"side allowed ({LIMIT_VARIABLE}); read at {pixels.shape[1]}x{pixels.shape[0]}")
        return TextureImage(path, np.ascontiguousarray(pixels), eight_bit, modes)

    def _read_udim(self, pattern: str) -> TextureImage | str:
        """Tiles 1001-1100 of a <UDIM> path, resized to the largest tile, as layers; together
        they hold no more texels than one texture of the size limit."""
        paths = [(tile, pattern.replace("<UDIM>", str(tile))) for tile in range(1001, 1101)]
        paths = [(tile, path) for tile, path in paths if os.path.exists(path)]
        if not paths:
            return "no UDIM tiles (1001-1100) found"
        limit = max(1, int(max_texture_size() / math.sqrt(len(paths))))
        found = []
        for tile, path in paths:
            image = self._read(path, limit)
            if isinstance(image, str):
                return f"tile {tile}: {image}"
            found.append((tile, image))
        h = max(img.pixels.shape[0] for _, img in found)
        w = max(img.pixels.shape[1] for _, img in found)
        c = max(img.channels for _, img in found)
        layers = []
        for _, img in found:
            px = img.pixels.astype(np.float32) / (255.0 if img.eight_bit else 1.0)
            if px.shape[2] < c:  # grey tiles among colour ones
                px = np.concatenate([np.repeat(px[..., :1], min(3, c), -1),
                                     np.ones(px.shape[:2] + (c - min(3, c),), np.float32)], -1)[..., :c]
            if px.shape[:2] != (h, w):
                buf = oiio.ImageBufAlgo.resize(oiio.ImageBuf(np.ascontiguousarray(px)),
                                               roi=oiio.ROI(0, w, 0, h, 0, 1, 0, c))
                px = np.asarray(buf.get_pixels(oiio.FLOAT)).reshape(h, w, c)
            layers.append(px)
        first = found[0][1]
        return TextureImage(pattern, np.stack(layers), first.eight_bit, first.wrap,
                            tuple(t for t, _ in found))

    def close(self) -> None:
        for tmp in self._tmp:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        self._tmp.clear()
