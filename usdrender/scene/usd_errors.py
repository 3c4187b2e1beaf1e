"""USD's errors as one readable line, even when their text is not UTF-8 (USD quotes the bytes
of a broken layer, and its Python bindings then fail to decode the message itself)."""

from __future__ import annotations

MAX_SCAN = 64 << 20  # bytes of a text layer searched for the first byte that is not UTF-8


def not_utf8(path: str) -> str | None:
    """Where a text layer stops being UTF-8 ("line 3, column 7, byte 0xff"), else None."""
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_SCAN)
    except OSError:
        return None
    if data.startswith(b"PXR-USDC") or data.startswith(b"PK"):  # crate and usdz are binary
        return None
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start >= len(data) - 4 and len(data) == MAX_SCAN:
            return None  # cut inside a character by the scan limit
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        return f"line {line}, column {column}, byte 0x{data[exc.start]:02x}"
    return None


def _text(item) -> str | None:
    try:
        return str(getattr(item, "commentary", None) or item)
    except UnicodeDecodeError:
        return None


def tf_error_text(exc, path: str) -> str:
    """The commentary of each error a Tf.ErrorException carries, without USD's source
    locations; text USD cannot decode is described by where the layer is not UTF-8."""
    parts = [_text(e) for e in (exc.args or (exc,))]
    if any(p is None for p in parts):
        where = not_utf8(path)
        return (f"not UTF-8 text at {where}" if where else
                "a layer it uses is not UTF-8 text")
    return " ".join(" ".join(parts).split())[:300]


def composition_error_text(err) -> str:
    text = _text(err)
    return " ".join(text.split()) if text is not None else \
        "a composition error whose text is not UTF-8 (a layer it uses has non-UTF-8 bytes)"
