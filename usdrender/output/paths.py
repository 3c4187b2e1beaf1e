"""Output confinement: every file a render will write, resolved and checked before anything
renders. A stage names its outputs (RenderProduct productName), and a downloaded stage must not
be able to write outside the output folder: names that resolve outside it (``..``, a symlink
that leads out) are refused, absolute names unless --allow-absolute-products, and names that
would overwrite each other or render.json."""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass, field
from pathlib import Path

from usdrender.errors import InputError
from usdrender.frames import expand_frame_tokens, frame_suffix

MANIFEST = "render.json"
DISPLAY_EXTENSIONS = (".png", ".jpg", ".jpeg", ".tif", ".tiff")  # get the display image
IMAGE_EXTENSIONS = (".exr", *DISPLAY_EXTENSIONS)


@dataclass
class OutputPlan:
    folder: Path
    # name as the render writes it -> final path; strings, not Paths: a long frame range plans
    # thousands, and every Path part is interned (sys.intern) as long as it lives
    files: dict[str, str] = field(default_factory=dict)
    absolute: list[str] = field(default_factory=list)  # allowed by --allow-absolute-products

    def folders(self) -> list[Path]:
        """The output folder and every folder an output lands in (where partial files of
        earlier runs may lie)."""
        return list(dict.fromkeys([self.folder, *(Path(os.path.dirname(p)) for p in self.files.values())]))

    def manifest(self) -> dict:
        return {"absolute_products": list(self.absolute)} if self.absolute else {}


def _real(path: str) -> str:
    return os.path.normcase(os.path.realpath(path))


# what a file's temporary name adds to its own: ".NAME.partial-PID@HOST.previous.EXT"
# (usdrender.output.files.partial_name, "previous" while a commit replaces an older file), with
# room for the largest process id Linux gives (pid_max is at most 2**22: 7 digits)
@functools.cache
def _temporary_overhead() -> int:
    from usdrender.output.files import HOST

    return len(f"..partial-{2**22}@{HOST}.previous".encode())


@functools.lru_cache(maxsize=256)  # a range asks once per file of every frame, in few folders
def _limit(folder: str, name: str, default: int) -> int:
    """``os.pathconf`` of the nearest folder that exists (NAME_MAX, PATH_MAX)."""
    while folder and not os.path.isdir(folder) and os.path.dirname(folder) != folder:
        folder = os.path.dirname(folder)
    try:
        return os.pathconf(folder or "/", name)
    except (OSError, ValueError):
        return default


def _check_length(owner: str, name: str, final: str) -> None:
    """ENAMETOOLONG before anything renders, not when the file is written: every folder name
    on the way and the file's temporary name must fit the file system's NAME_MAX, the whole
    temporary path its PATH_MAX."""
    shown = name if len(name) <= 60 else f"{name[:40]}...{name[-12:]}"
    name_max = _limit(os.path.dirname(final), "PC_NAME_MAX", 255)
    overhead = _temporary_overhead()
    parts = final.split(os.sep)
    for i, part in enumerate(parts):
        size = len(os.fsencode(part))
        last = i == len(parts) - 1
        if size + (overhead if last else 0) > name_max:
            what = "its file name" if last else f"the folder name {part[:20]}..."
            extra = f", less {overhead} for the temporary name it is first written under" if last else ""
            raise InputError(f"{owner} {shown!r}: {what} is {size} bytes; the file system takes names "
                             f"of up to {name_max} bytes{extra}")
    path_max = _limit(os.path.dirname(final), "PC_PATH_MAX", 4096)
    size = len(os.fsencode(final)) + overhead
    if size >= path_max:
        raise InputError(f"{owner} {shown!r}: the path it is written to would be {size} bytes; the "
                         f"file system takes paths of up to {path_max - 1} bytes")


def plan_outputs(folder: Path, outputs: list[tuple[str, str]], allow_absolute: bool = False
                 ) -> OutputPlan:
    """``outputs``: (who names it, file name) for every file of every frame. Raises InputError
    naming the first bad one; nothing is written."""
    root = _real(str(folder))
    plan = OutputPlan(folder)
    taken: dict[str, str] = {os.path.join(root, MANIFEST).casefold(): "the manifest"}
    parents: set[str] = set()
    for owner, name in outputs:
        if "\0" in name or not name.strip():
            raise InputError(f"{owner} {name!r}: not a file name")
        if os.path.isabs(name) and not allow_absolute:
            raise InputError(f"{owner} {name!r}: an absolute path; only names inside the output "
                             "folder are written unless --allow-absolute-products is given")
        final = _real(name if os.path.isabs(name) else os.path.join(root, name))
        inside = os.path.commonpath([root, final]) == root
        if not os.path.isabs(name) and (not inside or final == root):
            where = "is the output folder itself" if final == root else \
                f"resolves to {final}, outside the output folder {folder}"
            raise InputError(f"{owner} {name!r}: {where}")
        if name.endswith(("/", os.sep)) or os.path.isdir(final):
            raise InputError(f"{owner} {name!r}: names a folder, not a file")
        _check_length(owner, name, final)
        key = final.casefold()  # names that differ only in case collide on macOS and Windows
        if key in taken:
            raise InputError(f"{owner} {name!r}: writes {final}, as {taken[key]} does")
        if Path(name).suffix.lower() not in IMAGE_EXTENSIONS:
            raise InputError(f"{owner} {name!r}: usdrender writes EXR AOVs (.exr) and the display "
                             f"image ({', '.join(DISPLAY_EXTENSIONS)})")
        ancestors = [a.casefold() for a in _ancestors(final, root)]
        if key in parents or any(a in taken for a in ancestors):
            raise InputError(f"{owner} {name!r}: {final} would be a file of one output and a "
                             "folder of another")
        taken[key] = f"{owner} {name!r}"
        parents.update(ancestors)
        plan.files[name] = final
        if os.path.isabs(name):
            plan.absolute.append(name)
    return plan


def _ancestors(final: str, root: str) -> list[str]:
    """The folders between ``root`` (or the file system's root) and ``final``."""
    out, parent = [], os.path.dirname(final)
    while parent and parent != root and os.path.dirname(parent) != parent:
        out.append(parent)
        parent = os.path.dirname(parent)
    return out


def render_outputs(products, aov_files: dict[str, str], frames: list[float], padding: int,
                   numbered: bool) -> list[tuple[str, str]]:
    """(owner, file name) of everything a render writes, every frame: the RenderProducts'
    files when the stage has products, else the pipeline's AOV files (AOV name -> its file
    name, as AovSpec.filename gives it)."""
    from usdrender.output.writer import numbered as with_suffix

    out = []
    for frame in frames:
        at = f" at frame {frame:g}" if numbered else ""
        if products:
            out += [(f"{p.path}.productName{at}", expand_frame_tokens(p.name, frame, padding, numbered))
                    for p in products]
            continue
        suffix = f".{frame_suffix(frame, padding)}" if numbered else ""
        out += [(f"AOV {aov}{at}", with_suffix(name, suffix)) for aov, name in aov_files.items()]
    return out
