"""Error types and the exit codes they map to (idiff-style: 0 ok, 1 internal, 2 bad input;
`compare` keeps 2 for images that differ and uses 4 for input it cannot use)."""

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_BAD_INPUT = 2
EXIT_UNUSABLE = 4  # compare: an unreadable image or thresholds file, a usage error
EXIT_FRAMES_FAILED = 5  # render: the range finished but some frames failed (render.json says which)


class UsdRenderError(Exception):
    """Base class for errors whose message is shown to the user as one line."""

    exit_code = EXIT_INTERNAL


class InputError(UsdRenderError):
    """The user's input (stage, pipeline, flags, output folder) is wrong."""

    exit_code = EXIT_BAD_INPUT


class StrictError(InputError):
    """A problem in the stage under --strict: it stops a frame range too (exit 2), where another
    frame's failure would let the range go on (exit 5)."""


class PassParamError(InputError):
    """A pass instance's parameter is wrong where only GL can tell (a shader that does not
    compile, a uniform it does not declare). ``key``: the parameter's path in the pass's
    entry, so that the pipeline can name its file and line."""

    def __init__(self, key: tuple, message: str):
        super().__init__(message)
        self.key, self.detail = tuple(key), message


class GLUnavailableError(UsdRenderError):
    """No usable OpenGL 4.3 context could be made."""

    exit_code = EXIT_BAD_INPUT


class UnusableInputError(UsdRenderError):
    """compare's input cannot be used at all (exit 4: 2 means the images differ)."""

    exit_code = EXIT_UNUSABLE


def listing(items: list[str], noun: str, shown: int = 5) -> str:
    """What exists, for a "not found" message: "1 camera: /A", "12 cameras, the first 5: /A,
    /B, /C, /D, /E", "no cameras" (``noun`` singular; its plural adds an s)."""
    if not items:
        return f"no {noun}s"
    counted = f"{len(items)} {noun}{'' if len(items) == 1 else 's'}"
    if len(items) > shown:
        counted += f", the first {shown}"
    return f"{counted}: {', '.join(items[:shown])}"
