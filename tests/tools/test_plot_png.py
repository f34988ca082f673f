"""tools/plot_png.py: the PNG decodes (chunk CRCs, IHDR, pixels) and lines land where the data says."""
import struct
import zlib

import numpy as np
import pytest

from plot_png import Axes, Series, draw_polyline, encode_png, loglog_plot, text_mask, tile, write_png


def decode_png(data):
    """Minimal PNG reader for what encode_png writes: returns (IHDR fields, (H, W, 3) uint8); checks every CRC."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, chunks = 8, []
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length:pos + 12 + length])
        assert crc == zlib.crc32(kind + body) & 0xFFFFFFFF, kind
        chunks.append((kind, body))
        pos += 12 + length
    assert [k for k, _ in chunks][0] == b"IHDR" and chunks[-1][0] == b"IEND"
    w, h, depth, ctype, comp, filt, interlace = struct.unpack(">IIBBBBB", chunks[0][1])
    raw = zlib.decompress(b"".join(b for k, b in chunks if k == b"IDAT"))
    rows = np.frombuffer(raw, np.uint8).reshape(h, 1 + 3 * w)
    assert np.all(rows[:, 0] == 0)                     # filter type 0 (None) on every row
    return (w, h, depth, ctype, comp, filt, interlace), rows[:, 1:].reshape(h, w, 3)


def test_png_round_trip_is_exact():
    rng = np.random.default_rng(3)
    img = rng.integers(0, 256, (37, 53, 3), dtype=np.uint8)
    ihdr, back = decode_png(encode_png(img))
    assert ihdr == (53, 37, 8, 2, 0, 0, 0)
    assert np.array_equal(back, img)


def test_corrupt_chunk_fails_crc():
    data = bytearray(encode_png(np.zeros((4, 4, 3), np.uint8)))
    data[20] ^= 1                                       # a byte inside IHDR's data
    with pytest.raises(AssertionError):
        decode_png(bytes(data))


def test_plot_size_and_written_file(tmp_path):
    img, _ = loglog_plot([Series([1, 10], [1, 0.1], "a")], title="T", xlabel="x", ylabel="y", width=300, height=200)
    assert img.shape == (200, 300, 3) and img.dtype == np.uint8
    write_png(tmp_path / "p.png", img)
    ihdr, back = decode_png((tmp_path / "p.png").read_bytes())
    assert ihdr[:2] == (300, 200) and np.array_equal(back, img)


def test_lines_and_markers_land_on_the_data():
    red, blue = (230, 0, 0), (0, 0, 230)
    x = np.array([1.0, 10.0, 100.0])
    a = Series(x, 1.0 / np.sqrt(x), "a", color=red, marker="s")
    b = Series(x, 0.5 / x, "b", color=blue, marker="", dashed=False)
    img, ax = loglog_plot([a, b], xlim=(0.5, 200), ylim=(1e-3, 2), legend=None)
    is_red = np.all(img == red, axis=2)
    is_blue = np.all(img == blue, axis=2)
    # every data point of series a is a red marker centre; b's line passes through its midpoint in log space
    for xi, yi in zip(a.x, a.y):
        c, r = ax.to_pixel(xi, yi)
        assert is_red[int(round(r)), int(round(c))]
    c, r = ax.to_pixel(np.sqrt(10.0), 0.5 / np.sqrt(10.0))   # on the straight log-log segment 1 -> 10
    assert is_blue[int(round(r)), int(round(c))]
    # and nowhere near a point that is not on b: 2x above its line
    c, r = ax.to_pixel(np.sqrt(10.0), 1.0 / np.sqrt(10.0))
    assert not is_blue[int(round(r)) - 3:int(round(r)) + 4, int(round(c)) - 3:int(round(c)) + 4].any()
    # the map itself: limits go to the frame
    assert np.allclose(ax.to_pixel(0.5, 1e-3), (ax.left, ax.bottom))
    assert np.allclose(ax.to_pixel(200, 2), (ax.right, ax.top))


def test_polyline_covers_a_horizontal_segment_exactly():
    img = np.zeros((20, 40, 3), np.uint8)
    draw_polyline(img, [5.0, 30.0], [10.0, 10.0], (255, 255, 255), width=1)
    lit = np.argwhere(img[..., 0] == 255)
    assert set(lit[:, 0]) == {10}
    assert lit[:, 1].min() == 5 and lit[:, 1].max() == 30 and len(lit) == 26


def test_dashed_line_has_gaps_and_clipping_holds():
    img = np.zeros((20, 200, 3), np.uint8)
    ax = Axes(left=0, top=0, right=100, bottom=19, log_xlim=(0, 1), log_ylim=(0, 1))
    draw_polyline(img, [0.0, 199.0], [10.0, 10.0], (255, 0, 0), width=1, dashed=True, clip=ax.clip)
    row = img[10, :, 0] == 255
    assert row[1:100].any() and not row[1:100].all()    # dashes and gaps
    assert not row[100:].any()                          # nothing beyond the plot's right edge


def test_text_and_tile():
    m = text_mask("1e-3", scale=2)
    assert m.shape == (14, 2 * (4 * 6 - 1)) and m.any()
    assert not text_mask(" ").any()
    t = tile([np.zeros((5, 7, 3), np.uint8)] * 3, cols=2)
    assert t.shape == (10, 14, 3) and np.all(t[5:, 7:] == 255)


def test_blender_reads_the_png(tmp_path):
    """An independent decoder: Blender's image loader gives the same pixels (bottom row first, 0..1)."""
    bpy = pytest.importorskip("bpy")
    rng = np.random.default_rng(5)
    img = rng.integers(0, 256, (9, 13, 3), dtype=np.uint8)
    path = tmp_path / "b.png"
    write_png(path, img)
    image = bpy.data.images.load(str(path))
    try:
        assert tuple(image.size) == (13, 9)
        px = np.empty(13 * 9 * 4, np.float32)
        image.pixels.foreach_get(px)
        rgb = px.reshape(9, 13, 4)[::-1, :, :3]
        assert np.abs(rgb * 255.0 - img).max() < 0.51
    finally:
        bpy.data.images.remove(image)
