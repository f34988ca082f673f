"""A small log-log line-plot writer: NumPy arrays in, an RGB PNG out, with no plotting library.

    from plot_png import Series, loglog_plot, tile, write_png
    img, axes = loglog_plot([Series(t, err, "Kajiya"), Series(t2, err2, "Cycles", dashed=True)],
                            title="Cornell box", xlabel="time (s)", ylabel="relMSE")
    write_png("plot.png", tile([img, img2], cols=2))

An image is an (H, W, 3) uint8 array, row 0 at the top. Axes map data to pixel centres: axes.to_pixel(x, y)
gives (column, row) floats; a line between two data points covers the pixels of the segment between their mapped
centres (thickness ``Series.width``). Log ticks at every decade (labelled; 2 and 5 in between too when the range
spans under two decades), minor ticks at 2..9. Text uses an embedded 5 x 7 bitmap font (ASCII plus a few signs),
scaled by whole pixels. The PNG is 8-bit RGB, one zlib-compressed IDAT, filter type 0 on every row.
"""
import dataclasses
import struct
import zlib

import numpy as np

# --- font: 7 rows of 5 bits per glyph (bit 4 = leftmost column), as 14 hex digits ---------------------------------
_FONT_HEX = {
    " ": "00000000000000", "0": "0E11131519110E", "1": "040C040404040E", "2": "0E11010204081F",
    "3": "1F02040201110E", "4": "02060A121F0202", "5": "1F101E0101110E", "6": "0608101E11110E",
    "7": "1F010204080808", "8": "0E11110E11110E", "9": "0E11110F01020C",
    "A": "0E11111F111111", "B": "1E11111E11111E", "C": "0E11101010110E", "D": "1C12111111121C",
    "E": "1F10101E10101F", "F": "1F10101E101010", "G": "0E11101711110F", "H": "1111111F111111",
    "I": "0E04040404040E", "J": "0702020202120C", "K": "11121418141211", "L": "1010101010101F",
    "M": "111B1515111111", "N": "11111915131111", "O": "0E11111111110E", "P": "1E11111E101010",
    "Q": "0E11111115120D", "R": "1E11111E141211", "S": "0F10100E01011E", "T": "1F040404040404",
    "U": "1111111111110E", "V": "11111111110A04", "W": "1111111515150A", "X": "11110A040A1111",
    "Y": "11110A04040404", "Z": "1F01020408101F",
    "a": "00000E010F110F", "b": "1010161911111E", "c": "00000E1010110E", "d": "01010D1311110F",
    "e": "00000E111F100E", "f": "0609081C080808", "g": "00000F110F010E", "h": "10101619111111",
    "i": "04000C0404040E", "j": "0200060202120C", "k": "10101214181412", "l": "0C04040404040E",
    "m": "00001A15151111", "n": "00001619111111", "o": "00000E1111110E", "p": "00001E111E1010",
    "q": "00000D130F0101", "r": "00001619101010", "s": "00000E100E011E", "t": "08081C08080906",
    "u": "0000111111130D", "v": "00001111110A04", "w": "0000111115150A", "x": "0000110A040A11",
    "y": "000011110F010E", "z": "00001F0204081F",
    ".": "00000000000C0C", ",": "000000000C0408", "-": "0000001F000000", "+": "0004041F040400",
    "/": "00010204081000", "(": "02040808080402", ")": "08040202020408", ":": "000C0C000C0C00",
    "=": "00001F001F0000", "%": "18190204081303", "'": "04040800000000", "_": "0000000000001F",
    "[": "0E08080808080E", "]": "0E02020202020E", "<": "02040810080402", ">": "08040201020408",
    "*": "0004150E150400", "^": "040A1100000000", "!": "04040404040004", "?": "0E110102040004",
    "|": "04040404040404", "#": "0A0A1F0A1F0A0A", "~": "00000815020000", ";": "000C0C000C0408",
    "×": "00110A040A1100", "²": "0C0204080E0000", "−": "0000001F000000", "→": "0004021F020400",
    "≈": "00081502081502", "·": "00000004000000",
}
_UNKNOWN = "1F111111111F00"
GLYPH_W, GLYPH_H, ADVANCE = 5, 7, 6


def _glyph(ch):
    code = _FONT_HEX.get(ch, _UNKNOWN)
    rows = np.array([int(code[i:i + 2], 16) for i in range(0, 14, 2)], np.uint8)
    return (rows[:, None] >> np.arange(GLYPH_W - 1, -1, -1)) & 1 == 1        # (7, 5) bool


def text_mask(s, scale=1):
    """(h, w) bool bitmap of string ``s`` in the 5 x 7 font, each font pixel a ``scale`` x ``scale`` block."""
    if not s:
        return np.zeros((GLYPH_H * scale, 0), bool)
    m = np.zeros((GLYPH_H, ADVANCE * len(s) - 1), bool)
    for i, ch in enumerate(s):
        m[:, i * ADVANCE:i * ADVANCE + GLYPH_W] = _glyph(ch)
    return np.kron(m, np.ones((scale, scale), bool)) if scale > 1 else m


def draw_text(img, s, x, y, color=(0, 0, 0), scale=1, anchor="lt", rotate=False):
    """Draw ``s`` into ``img`` at pixel (x = column, y = row). anchor: two letters, horizontal l/c/r and vertical
    t/m/b (e.g. 'ct' = centre-top). rotate: 90 degrees counter-clockwise (reads bottom to top)."""
    m = text_mask(s, scale)
    if rotate:
        m = np.rot90(m)
    h, w = m.shape
    x0 = int(round(x - {"l": 0, "c": w / 2, "r": w}[anchor[0]]))
    y0 = int(round(y - {"t": 0, "m": h / 2, "b": h}[anchor[1]]))
    rows, cols = np.nonzero(m)
    _set(img, rows + y0, cols + x0, color)
    return w, h


def _set(img, rows, cols, color, clip=None):
    """Colour the pixels (rows, cols) that fall inside the image (and inside clip = (r0, r1, c0, c1))."""
    r0, r1, c0, c1 = clip if clip is not None else (0, img.shape[0], 0, img.shape[1])
    ok = (rows >= r0) & (rows < r1) & (cols >= c0) & (cols < c1)
    img[rows[ok], cols[ok]] = color


# --- plotting -------------------------------------------------------------------------------------------------------

PALETTE = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75),
           (227, 119, 194), (127, 127, 127)]


@dataclasses.dataclass
class Series:
    """One line: x and y data (positive values; others are dropped), a legend label, colour (RGB 0..255; default
    from PALETTE by position), dashed or solid, marker 'o' (disc), 's' (square), 'd' (diamond), '^' (triangle),
    'x' (cross) or '' (none), line width in pixels."""
    x: object
    y: object
    label: str = ""
    color: tuple = None
    dashed: bool = False
    marker: str = "o"
    width: int = 2


@dataclasses.dataclass
class Axes:
    """The data -> pixel map of one plot: plot rectangle (left, top, right, bottom) in pixels (inclusive of the
    frame) and the log10 data limits."""
    left: int
    top: int
    right: int
    bottom: int
    log_xlim: tuple
    log_ylim: tuple

    def to_pixel(self, x, y):
        """(column, row) float pixel coordinates of data points (x, y) (arrays or scalars, > 0)."""
        fx = (np.log10(x) - self.log_xlim[0]) / (self.log_xlim[1] - self.log_xlim[0])
        fy = (np.log10(y) - self.log_ylim[0]) / (self.log_ylim[1] - self.log_ylim[0])
        return self.left + fx * (self.right - self.left), self.bottom - fy * (self.bottom - self.top)

    @property
    def clip(self):
        return self.top + 1, self.bottom, self.left + 1, self.right


def _log_limits(values, pad=0.05):
    """log10 limits around positive ``values``: padded by ``pad`` of the span, at least 0.6 decade wide."""
    lv = np.log10(values)
    lo, hi = float(lv.min()), float(lv.max())
    if hi - lo < 0.6:
        mid = 0.5 * (lo + hi)
        lo, hi = mid - 0.3, mid + 0.3
    span = hi - lo
    return lo - pad * span, hi + pad * span


def _tick_label(v):
    k = np.log10(v)
    if abs(k - round(k)) < 1e-9 and not -3 <= round(k) <= 4:
        return f"1e{int(round(k))}"
    if v >= 1e5 or v < 1e-3:
        return f"{v:.0e}".replace("e+0", "e").replace("e-0", "e-").replace("e+", "e")
    return f"{v:g}"


def _ticks(log_lim):
    """(major values, minor values) inside the limits: majors at decades (plus 2 and 5 when under two decades)."""
    d0, d1 = int(np.floor(log_lim[0])), int(np.ceil(log_lim[1]))
    decades = 10.0 ** np.arange(d0, d1 + 1)
    mults = np.arange(1, 10)
    every = (decades[:, None] * mults[None]).ravel()
    inside = every[(np.log10(every) >= log_lim[0] - 1e-9) & (np.log10(every) <= log_lim[1] + 1e-9)]
    lead = np.round(inside / 10.0 ** np.floor(np.log10(inside) + 1e-9)).astype(int)
    major_mults = (1,) if (lead == 1).sum() >= 2 else (1, 2, 5)
    is_major = np.isin(lead, major_mults)
    return inside[is_major], inside[~is_major]


def _stamp(radius, kind):
    """(k, 2) integer (drow, dcol) offsets of a marker or a line's cross-section."""
    r = int(np.ceil(radius))
    dr, dc = np.mgrid[-r:r + 1, -r:r + 1]
    if kind == "s":
        keep = np.ones_like(dr, bool)
    elif kind == "d":
        keep = np.abs(dr) + np.abs(dc) <= radius
    elif kind == "^":
        keep = (dr >= -r) & (np.abs(dc) <= (dr + r) / 2.0 + 0.5)
    elif kind == "x":
        keep = (np.abs(np.abs(dr) - np.abs(dc)) < 1)
    else:
        keep = dr * dr + dc * dc <= radius * radius + 0.25
    return np.stack([dr[keep], dc[keep]], axis=1)


def draw_polyline(img, cols, rows, color, width=2, dashed=False, clip=None):
    """Draw the segments between consecutive (col, row) float pixel points, ``width`` pixels thick (dashes of 8 px
    with 5 px gaps when ``dashed``); vectorised over all sample points of all segments."""
    cols, rows = np.asarray(cols, np.float64), np.asarray(rows, np.float64)
    if len(cols) < 2:
        return
    seg = np.hypot(np.diff(cols), np.diff(rows))
    n = np.maximum(np.ceil(seg * 2).astype(int), 1)                 # samples per segment, every half pixel
    idx = np.repeat(np.arange(len(seg)), n)
    f = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n, n)
    c = cols[idx] + f * np.diff(cols)[idx]
    r = rows[idx] + f * np.diff(rows)[idx]
    if dashed:
        arc = np.concatenate([[0.0], np.cumsum(seg)])[idx] + f * seg[idx]
        keep = np.mod(arc, 13.0) < 8.0
        c, r = c[keep], r[keep]
    c = np.append(c, cols[-1])
    r = np.append(r, rows[-1])
    offs = _stamp((width - 1) / 2.0, "o") if width > 1 else np.zeros((1, 2), int)
    rr = (np.rint(r)[:, None] + offs[None, :, 0]).ravel().astype(int)
    cc = (np.rint(c)[:, None] + offs[None, :, 1]).ravel().astype(int)
    _set(img, rr, cc, color, clip)


def draw_markers(img, cols, rows, color, kind="o", radius=3.5, clip=None):
    if not kind:
        return
    offs = _stamp(radius, kind)
    rr = (np.rint(rows)[:, None] + offs[None, :, 0]).ravel().astype(int)
    cc = (np.rint(cols)[:, None] + offs[None, :, 1]).ravel().astype(int)
    _set(img, rr, cc, color, clip)


def loglog_plot(series, title="", xlabel="", ylabel="", width=560, height=420, xlim=None, ylim=None,
                legend="best", guides=()):
    """Draw a log-log line plot; returns (image (height, width, 3) uint8, Axes).

    series: Series list; xlim/ylim: (min, max) data limits (default: the data's range, padded); legend: 'best'
    (the corner whose box covers the fewest drawn data pixels), 'upper right', 'upper left', 'lower left', 'lower
    right' or None; guides: extra thin grey Series (e.g. a slope reference) drawn under the data and listed in the
    legend when labelled."""
    img = np.full((height, width, 3), 255, np.uint8)
    data = [(np.asarray(s.x, np.float64), np.asarray(s.y, np.float64)) for s in series]
    data = [(x[(x > 0) & (y > 0) & np.isfinite(x) & np.isfinite(y)], y[(x > 0) & (y > 0) & np.isfinite(x)
                                                                         & np.isfinite(y)]) for x, y in data]
    all_x = np.concatenate([x for x, _ in data] + [np.ones(0)])
    all_y = np.concatenate([y for _, y in data] + [np.ones(0)])
    lxl = tuple(np.log10(xlim)) if xlim else (_log_limits(all_x) if len(all_x) else (0.0, 1.0))
    lyl = tuple(np.log10(ylim)) if ylim else (_log_limits(all_y) if len(all_y) else (0.0, 1.0))
    ax = Axes(left=62, top=34 if title else 12, right=width - 14, bottom=height - 44, log_xlim=lxl, log_ylim=lyl)
    black, grid, minor = (0, 0, 0), (225, 225, 225), (120, 120, 120)

    # grid lines and ticks
    for axis, lim in (("x", lxl), ("y", lyl)):
        majors, minors = _ticks(lim)
        for v, is_major in [(v, True) for v in majors] + [(v, False) for v in minors]:
            if axis == "x":
                c = int(round(ax.to_pixel(v, 10.0 ** lyl[0])[0]))
                if is_major:
                    img[ax.top:ax.bottom, c] = grid
                img[ax.bottom - (6 if is_major else 3):ax.bottom, c] = black if is_major else minor
                if is_major:
                    draw_text(img, _tick_label(v), c, ax.bottom + 5, black, anchor="ct")
            else:
                r = int(round(ax.to_pixel(10.0 ** lxl[0], v)[1]))
                if is_major:
                    img[r, ax.left:ax.right] = grid
                img[r, ax.left:ax.left + (6 if is_major else 3)] = black if is_major else minor
                if is_major:
                    draw_text(img, _tick_label(v), ax.left - 5, r, black, anchor="rm")
    # frame
    img[ax.top, ax.left:ax.right + 1] = black
    img[ax.bottom, ax.left:ax.right + 1] = black
    img[ax.top:ax.bottom + 1, ax.left] = black
    img[ax.top:ax.bottom + 1, ax.right] = black

    styled = []
    for g in guides:
        styled.append((g, g.color or (150, 150, 150)))
    for i, s in enumerate(series):
        styled.append((s, s.color or PALETTE[i % len(PALETTE)]))
    before = img.copy()
    for s, color in styled:
        x, y = np.asarray(s.x, np.float64), np.asarray(s.y, np.float64)
        ok = (x > 0) & (y > 0) & np.isfinite(x) & np.isfinite(y)
        c, r = ax.to_pixel(x[ok], y[ok])
        draw_polyline(img, c, r, color, s.width, s.dashed, ax.clip)
        draw_markers(img, c, r, color, s.marker, clip=ax.clip)

    if title:
        draw_text(img, title, (ax.left + ax.right) / 2, 8, black, scale=2, anchor="ct")
    if xlabel:
        draw_text(img, xlabel, (ax.left + ax.right) / 2, height - 8, black, anchor="cb")
    if ylabel:
        draw_text(img, ylabel, 6, (ax.top + ax.bottom) / 2, black, anchor="lm", rotate=True)
    labelled = [(s, color) for s, color in styled if s.label]
    if legend and labelled:
        ink = np.any(img != before, axis=2)                  # pixels the data drew
        _legend(img, ax, labelled, legend, ink)
    return img, ax


CORNERS = ("upper right", "upper left", "lower left", "lower right")


def _legend(img, ax, entries, where, ink):
    line_h, swatch = 12, 26
    w = 8 + swatch + 6 + max(len(s.label) for s, _ in entries) * ADVANCE + 6
    h = 6 + line_h * len(entries) + 2

    def origin(corner):
        return (ax.right - w - 6 if "right" in corner else ax.left + 6,
                ax.top + 6 if "upper" in corner else ax.bottom - h - 6)

    if where == "best":                                      # first corner with the least data under the box
        covered = [ink[y:y + h, x:x + w].sum() for x, y in map(origin, CORNERS)]
        where = CORNERS[int(np.argmin(covered))]
    x0, y0 = origin(where)
    img[y0:y0 + h, x0:x0 + w] = 255
    img[y0, x0:x0 + w] = img[y0 + h - 1, x0:x0 + w] = (160, 160, 160)
    img[y0:y0 + h, x0] = img[y0:y0 + h, x0 + w - 1] = (160, 160, 160)
    for i, (s, color) in enumerate(entries):
        yc = y0 + 6 + i * line_h + 3
        draw_polyline(img, [x0 + 6, x0 + 6 + swatch], [yc, yc], color, s.width, s.dashed)
        draw_markers(img, np.array([x0 + 6 + swatch / 2]), np.array([yc]), color, s.marker, radius=3)
        draw_text(img, s.label, x0 + 8 + swatch + 6, yc, (0, 0, 0), anchor="lm")


def tile(images, cols, pad=0, background=255):
    """Arrange equally sized (H, W, 3) images in a grid of ``cols`` columns (row-major); empty cells are blank."""
    h, w, _ = images[0].shape
    rows = -(-len(images) // cols)
    out = np.full((rows * h + (rows - 1) * pad, cols * w + (cols - 1) * pad, 3), background, np.uint8)
    for i, im in enumerate(images):
        r, c = divmod(i, cols)
        out[r * (h + pad):r * (h + pad) + h, c * (w + pad):c * (w + pad) + w] = im
    return out


# --- PNG --------------------------------------------------------------------------------------------------------------

def _chunk(kind, data):
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def encode_png(rgb):
    """PNG bytes of an (H, W, 3) uint8 image (8-bit truecolour, no interlace, filter 0 on each row)."""
    rgb = np.ascontiguousarray(rgb, np.uint8)
    h, w, c = rgb.shape
    if c != 3:
        raise ValueError("encode_png takes (H, W, 3) RGB")
    raw = np.concatenate([np.zeros((h, 1), np.uint8), rgb.reshape(h, w * 3)], axis=1).tobytes()
    ihdr = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", zlib.compress(raw, 9))
            + _chunk(b"IEND", b""))


def write_png(path, rgb):
    """Write an (H, W, 3) uint8 image as a PNG file."""
    with open(path, "wb") as fh:
        fh.write(encode_png(rgb))
