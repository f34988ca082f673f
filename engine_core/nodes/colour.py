"""Colour kernels with Cycles' semantics (util/color.h, svm_mix.h, svm_hsv.h, svm_gamma.h, svm_brightness.h,
svm_invert.h, svm_ramp.h): HSV / HSL conversions, the Mix node's blend modes, Invert, RGB to BW, Hue/Saturation/
Value, Gamma, Bright/Contrast, Color Ramp and the curves, over arrays.

Colours are scene-linear (N, 3) (or (3,) folded), factors (N,) (or ()); results that Cycles clamps at 0 are
clamped here too, so a negative colour never reaches a BSDF.
"""
import numpy as np

from .expr import LUMINANCE, kernel, lift
from .maths import f64, safe_div


# --- HSV, HSL (Cycles' color_util rgb_to_hsv / hsv_to_rgb, rgb_to_hsl / hsl_to_rgb) --------------------------------

def rgb_to_hsv(rgb):
    """Cycles' rgb_to_hsv: (..., 3) -> (h in [0, 1), s, v); grey gives h = s = 0."""
    rgb = f64(rgb)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    cmax, cmin = np.maximum(np.maximum(r, g), b), np.minimum(np.minimum(r, g), b)
    cdelta = cmax - cmin
    v = cmax
    s = np.where(cmax != 0.0, cdelta / np.where(cmax != 0.0, cmax, 1.0), 0.0)
    safe = np.where(cdelta != 0.0, cdelta, 1.0)
    cr, cg, cb = (cmax - r) / safe, (cmax - g) / safe, (cmax - b) / safe
    h = np.where(r == cmax, cb - cg, np.where(g == cmax, 2.0 + cr - cb, 4.0 + cg - cr)) / 6.0
    h = np.where(h < 0.0, h + 1.0, h)
    h = np.where(s != 0.0, h, 0.0)
    return np.stack([h, s, v], axis=-1)


def hsv_to_rgb(hsv):
    """Cycles' hsv_to_rgb: (..., 3) (h wraps at 1) -> rgb."""
    hsv = f64(hsv)
    h, s, v = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    h = np.where(h == 1.0, 0.0, h) * 6.0
    i = np.floor(h)
    f = h - i
    p, q, t = v * (1.0 - s), v * (1.0 - s * f), v * (1.0 - s * (1.0 - f))
    i = np.mod(i, 6.0)
    r = np.select([i == 0, i == 1, i == 2, i == 3, i == 4], [v, q, p, p, t], v)
    g = np.select([i == 0, i == 1, i == 2, i == 3, i == 4], [t, v, v, q, p], p)
    b = np.select([i == 0, i == 1, i == 2, i == 3, i == 4], [p, p, t, v, v], q)
    rgb = np.stack([r, g, b], axis=-1)
    return np.where((s != 0.0)[..., None], rgb, v[..., None] * np.ones(3))


def rgb_to_hsl(rgb):
    """(..., 3) rgb -> (h in [0, 1), s, l); l = min(1, (max + min) / 2), grey gives h = s = 0."""
    rgb = f64(rgb)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    cmax, cmin = np.maximum(np.maximum(r, g), b), np.minimum(np.minimum(r, g), b)
    l = np.minimum(1.0, (cmax + cmin) * 0.5)
    d = cmax - cmin
    grey = d == 0.0
    dd = np.where(grey, 1.0, d)
    denom = np.where(l > 0.5, 2.0 - cmax - cmin, cmax + cmin)
    s = np.where(grey, 0.0, d / np.where(denom != 0.0, denom, 1.0))
    h = np.where(cmax == r, (g - b) / dd + np.where(g < b, 6.0, 0.0),
                 np.where(cmax == g, (b - r) / dd + 2.0, (r - g) / dd + 4.0)) / 6.0
    return np.stack([np.where(grey, 0.0, h), s, l], axis=-1)


def hsl_to_rgb(hsl):
    """(..., 3) (h, s, l) -> rgb: the hue's saturated primary mix scaled by the chroma (1 - |2l - 1|) s, plus l."""
    hsl = f64(hsl)
    h, s, l = hsl[..., 0], hsl[..., 1], hsl[..., 2]
    nr = np.clip(np.abs(h * 6.0 - 3.0) - 1.0, 0.0, 1.0)
    ng = np.clip(2.0 - np.abs(h * 6.0 - 2.0), 0.0, 1.0)
    nb = np.clip(2.0 - np.abs(h * 6.0 - 4.0), 0.0, 1.0)
    chroma = (1.0 - np.abs(2.0 * l - 1.0)) * s
    return np.stack([(nr - 0.5) * chroma + l, (ng - 0.5) * chroma + l, (nb - 0.5) * chroma + l], axis=-1)


def _converter(convert, label):
    def node(ctx, color):
        return convert(color)
    node.__doc__ = f"{label}: Cycles' {convert.__name__}."
    return node


for _op, _convert, _label in (("separate_hsl", rgb_to_hsl, "Separate Color (HSL)"),
                              ("combine_hsl", hsl_to_rgb, "Combine Color (HSL)"),
                              ("separate_hsv", rgb_to_hsv, "Separate Color (HSV)"),
                              ("combine_hsv", hsv_to_rgb, "Combine Color (HSV)")):
    kernel(_op)(_converter(_convert, _label))


# --- Mix (svm_mix.h) --------------------------------------------------------------------------------------------

def _blend_hue(t, a, b, keep_saturation):
    hb = rgb_to_hsv(b)
    ha = rgb_to_hsv(a)
    ha[..., 0] = hb[..., 0]
    if not keep_saturation:
        ha[..., 1] = hb[..., 1]
    mixed = a + t * (hsv_to_rgb(ha) - a)
    return np.where((hb[..., 1] != 0.0)[..., None], mixed, a)


def _blend_saturation(t, a, b, tm):
    ha, hb = rgb_to_hsv(a), rgb_to_hsv(b)
    out = ha.copy()
    out[..., 1] = tm[..., 0] * ha[..., 1] + t[..., 0] * hb[..., 1]
    return np.where((ha[..., 1] != 0.0)[..., None], hsv_to_rgb(out), a)


def _blend_value(t, a, b, tm):
    ha, hb = rgb_to_hsv(a), rgb_to_hsv(b)
    ha[..., 2] = tm[..., 0] * ha[..., 2] + t[..., 0] * hb[..., 2]
    return hsv_to_rgb(ha)


def _burn(t, tm, a, b):
    tmp = tm + t * b
    with np.errstate(all="ignore"):
        out = np.clip(1.0 - (1.0 - a) / np.where(tmp > 0.0, tmp, 1.0), 0.0, 1.0)
    return np.where(tmp <= 0.0, 0.0, out)


def _dodge(t, a, b):
    tmp = 1.0 - t * b
    with np.errstate(all="ignore"):
        ratio = a / np.where(tmp > 0.0, tmp, 1.0)
    out = np.where(tmp <= 0.0, 1.0, np.minimum(ratio, 1.0))
    return np.where(a != 0.0, out, a)


def _soft_light(t, tm, a, b):
    screen = 1.0 - (1.0 - b) * (1.0 - a)
    return tm * a + t * ((1.0 - a) * b * a + a * screen)


BLEND = {
    'MIX': lambda t, tm, a, b: tm * a + t * b,
    'DARKEN': lambda t, tm, a, b: np.minimum(a, b) * t + a * tm,
    'MULTIPLY': lambda t, tm, a, b: a * (tm + t * b),
    'BURN': _burn,
    'LIGHTEN': lambda t, tm, a, b: a + t * (np.maximum(a, b) - a),
    'SCREEN': lambda t, tm, a, b: 1.0 - (tm + t * (1.0 - b)) * (1.0 - a),
    'DODGE': lambda t, tm, a, b: _dodge(t, a, b),
    'ADD': lambda t, tm, a, b: a + t * b,
    'OVERLAY': lambda t, tm, a, b: np.where(a < 0.5, a * (tm + 2.0 * t * b),
                                            1.0 - (tm + 2.0 * t * (1.0 - b)) * (1.0 - a)),
    'SOFT_LIGHT': _soft_light,
    'LINEAR_LIGHT': lambda t, tm, a, b: np.where(b > 0.5, a + t * (2.0 * (b - 0.5)), a + t * (2.0 * b - 1.0)),
    'DIFFERENCE': lambda t, tm, a, b: a + t * (np.abs(a - b) - a),
    'EXCLUSION': lambda t, tm, a, b: np.maximum(a + t * ((a + b - 2.0 * a * b) - a), 0.0),
    'SUBTRACT': lambda t, tm, a, b: a - t * b,
    'DIVIDE': lambda t, tm, a, b: np.where(b != 0.0, tm * a + t * safe_div(a, b), a),
    'HUE': lambda t, tm, a, b: _blend_hue(t, a, b, keep_saturation=True),
    'SATURATION': lambda t, tm, a, b: _blend_saturation(t, a, b, tm),
    'VALUE': lambda t, tm, a, b: _blend_value(t, a, b, tm),
    'COLOR': lambda t, tm, a, b: _blend_hue(t, a, b, keep_saturation=False),
}


@kernel("mix.color")
def mix_color(ctx, fac, a, b, blend_type, clamp_factor, clamp_result):
    """Mix node (Color) and the legacy MixRGB: Cycles' svm_mix blend modes, factor and result clamps."""
    t = f64(fac)
    if clamp_factor:
        t = np.clip(t, 0.0, 1.0)
    a, b = f64(a), f64(b)
    t = t[..., None] * np.ones(3)
    t, a, b = np.broadcast_arrays(t, a, b)
    out = BLEND[blend_type](t, 1.0 - t, a, b)
    return np.clip(out, 0.0, 1.0) if clamp_result else out


@kernel("mix.value")
def mix_value(ctx, fac, a, b, clamp_factor, wf=1, wv=1):
    """Mix node (Float, Vector): a + t (b - a); a vector factor mixes per component (Non-Uniform)."""
    t = f64(fac)
    if clamp_factor:
        t = np.clip(t, 0.0, 1.0)
    t = lift(t, wf, wv)
    a, b = f64(a), f64(b)
    return a + t * (b - a)


# --- Invert, RGB to BW, colour adjustments (svm_invert.h, svm_hsv.h, svm_gamma.h, svm_brightness.h) ----------

@kernel("invert")
def invert(ctx, fac, color):
    """Invert Color: lerp(c, 1 - c, fac)."""
    fac = lift(fac, 1, 3)
    color = f64(color)
    return color + fac * ((1.0 - color) - color)


@kernel("rgb_to_bw")
def rgb_to_bw(ctx, color):
    """RGB to BW: the luminance of the scene-linear colour (Rec.709 Y)."""
    return f64(color) @ LUMINANCE


@kernel("hue_sat")
def hue_sat(ctx, hue, saturation, value, fac, color):
    """Hue/Saturation/Value: in HSV, h -> fract(h + hue + 0.5), s -> clamp(s saturation, 0, 1), v -> v value;
    mixed with the input by fac and clamped at 0 (a negative value never reaches a BSDF)."""
    color = f64(color)
    hsv = rgb_to_hsv(color)
    hue, saturation, value, fac = (f64(x) for x in (hue, saturation, value, fac))
    h = hsv[..., 0] + hue + 0.5
    hsv = np.stack(np.broadcast_arrays(h - np.floor(h), np.clip(hsv[..., 1] * saturation, 0.0, 1.0),
                                       hsv[..., 2] * value), axis=-1)
    fac = lift(fac, 1, 3)
    return np.maximum(fac * hsv_to_rgb(hsv) + (1.0 - fac) * color, 0.0)


@kernel("gamma")
def gamma(ctx, color, exponent):
    """Gamma node: c^gamma per positive channel (others unchanged); gamma = 0 gives white."""
    color, exponent = f64(color), lift(exponent, 1, 3)
    color, exponent = np.broadcast_arrays(color, exponent)
    with np.errstate(all="ignore"):
        out = np.where(color > 0.0, np.power(np.where(color > 0.0, color, 1.0), exponent), color)
    out = np.where(exponent == 0.0, 1.0, out)
    return np.where(np.isfinite(out), out, 0.0)


@kernel("bright_contrast")
def bright_contrast(ctx, color, bright, contrast):
    """Bright/Contrast: max((1 + contrast) c + bright - contrast / 2, 0) per channel."""
    bright, contrast = lift(bright, 1, 3), lift(contrast, 1, 3)
    return np.maximum((1.0 + contrast) * f64(color) + bright - 0.5 * contrast, 0.0)


# --- Color Ramp, curves (svm_ramp.h: tables baked at export) ------------------------------------------------------

def ramp_lookup(table, f, interpolate, extrapolate):
    """Cycles' rgb_ramp_lookup over a table (K, C) sampled at i / (K - 1): f in [0, 1] picks entry floor(f (K - 1))
    (and lerps to the next with ``interpolate``); outside [0, 1], ``extrapolate`` continues the end segment's
    slope, else f is clamped. f (N,) -> (N, C)."""
    table = f64(table)
    k = len(table)
    f = np.nan_to_num(f64(f), nan=0.0)
    x = np.clip(f, 0.0, 1.0) * (k - 1)
    i = np.clip(np.floor(x).astype(np.int64), 0, k - 1)
    t = (x - i)[..., None]
    out = table[i]
    if interpolate:
        out = np.where(t > 0.0, (1.0 - t) * out + t * table[np.minimum(i + 1, k - 1)], out)
    if extrapolate:
        lo = table[0] + (table[0] - table[1]) * (-f * (k - 1))[..., None]
        hi = table[-1] + (table[-1] - table[-2]) * ((f - 1.0) * (k - 1))[..., None]
        out = np.where((f < 0.0)[..., None], lo, np.where((f > 1.0)[..., None], hi, out))
    return out


@kernel("color_ramp")
def color_ramp(ctx, fac, table, interpolate):
    """Color Ramp node: RGBA (N, 4) from the ramp baked into ``table`` (257, 4) by Blender's own evaluation, looked
    up at clamp(fac, 0, 1) (linear between entries unless the ramp is CONSTANT), as Cycles does."""
    return ramp_lookup(table, fac, interpolate, extrapolate=False)


@kernel("curves.rgb")
def curves_rgb(ctx, fac, color, table, min_x, max_x, extrapolate):
    """RGB Curves and Vector Curves: each channel through its curve baked in ``table`` (K, 3) over [min_x, max_x]
    (outside: the end segment's slope continued with ``extrapolate``, else the end value), mixed with the input by
    fac: lerp(c, curve(c), fac)."""
    color = f64(color)
    rel = (color - min_x) / (max_x - min_x)
    mapped = np.stack([ramp_lookup(table[:, i:i + 1], rel[..., i], True, extrapolate)[..., 0] for i in range(3)],
                      axis=-1)
    fac = lift(fac, 1, 3)
    return (1.0 - fac) * color + fac * mapped


@kernel("curves.float")
def curves_float(ctx, fac, value, table, min_x, max_x, extrapolate):
    """Float Curve: value through the curve baked in ``table`` (K,) over [min_x, max_x] (outside as RGB Curves),
    mixed with the input by fac."""
    value, fac = f64(value), f64(fac)
    mapped = ramp_lookup(f64(table)[:, None], (value - min_x) / (max_x - min_x), True, extrapolate)[..., 0]
    return (1.0 - fac) * value + fac * mapped
