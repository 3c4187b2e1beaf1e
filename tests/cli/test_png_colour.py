"""beauty.png says what it holds: its colour chunk follows the OCIO display (sRGB, Display P3,
PQ, ...) and a Raw view writes none; a view that tone maps after our tone map is warned about."""

import struct

import pytest
from helpers.stages import DEFAULT_SCENE

pytestmark = pytest.mark.gl

COLOUR_CHUNKS = {b"sRGB", b"gAMA", b"cHRM", b"cICP", b"iCCP"}


def png_chunks(path) -> dict[bytes, bytes]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    chunks, pos = {}, 8
    while pos < len(data):
        (length,), kind = struct.unpack(">I", data[pos:pos + 4]), data[pos + 4:pos + 8]
        chunks[kind] = data[pos + 8:pos + 8 + length]
        pos += 12 + length
    return chunks


@pytest.mark.parametrize("display, view, chunks, cicp", [
    (None, None, {b"sRGB", b"gAMA", b"cHRM"}, None),
    ("Display P3 - Display", None, {b"cICP"}, (12, 13, 0, 1)),  # P3 primaries, sRGB transfer
    ("Rec.2100-PQ - Display", None, {b"cICP"}, (9, 16, 0, 1)),  # BT.2020, PQ
    ("Rec.1886 Rec.709 - Display", None, {b"gAMA"}, None),
    (None, "Raw", set(), None),
])
def test_png_tag_follows_the_display(render_to, display, view, chunks, cicp):
    out, manifest = render_to(DEFAULT_SCENE, resolution="16x16", pipeline="deferred_basic",
                              display=display, view=view)
    found = png_chunks(out / "beauty.png")
    assert set(found) & COLOUR_CHUNKS == chunks
    if cicp:
        assert tuple(found[b"cICP"]) == cicp
    assert manifest["colour"]["png_colour_space"] == (
        {None: "srgb_rec709_display", "Display P3 - Display": "srgb_p3d65_display",
         "Rec.2100-PQ - Display": "pq_rec2020_display",
         "Rec.1886 Rec.709 - Display": "g24_rec709_display"}[display] if view != "Raw" else None)


def test_a_product_png_is_tagged_too(tmp_path, render_to):
    from test_output_paths import _products_stage

    out, _ = render_to(_products_stage(tmp_path, "preview.png"), pipeline="forward",
                       display="Display P3 - Display")
    assert tuple(png_chunks(out / "preview.png")[b"cICP"]) == (12, 13, 0, 1)


ACES = "ACES 2.0 - SDR 100 nits (Rec.709)"


@pytest.mark.parametrize("view, overrides, warned", [
    (ACES, [], True),  # reinhard, then ACES: twice
    (ACES, ["tonemap.operator=none"], False),  # the view alone
    (None, [], False),  # reinhard, then the un-tone-mapped view picked for it
    ("Raw", [], False),
])
def test_double_tone_mapping_is_warned_about(render_to, view, overrides, warned):
    _, manifest = render_to(DEFAULT_SCENE, resolution="16x16", pipeline="deferred_basic", view=view,
                            overrides=overrides)
    twice = [w for w in manifest["warnings"] if "tone mapped twice" in w]
    assert bool(twice) == warned, manifest["warnings"]
    assert manifest["colour"]["view_tone_maps"] == (view == ACES)
