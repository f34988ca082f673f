"""Converter kernels with Cycles' semantics (svm_math_util.h, svm_color_util.h, svm_mapping.h), over arrays.

Floats are (N,) (or () folded), colours and vectors (N, 3) (or (3,)). "Safe" operations return 0 where Cycles'
do (division by 0, the square root of a negative number, ...), so a texture never puts NaN into a BSDF.
"""
import numpy as np

from .expr import kernel, lift


def _f(x):
    return np.asarray(x, np.float64)


def _safe_div(a, b):
    a, b = np.broadcast_arrays(_f(a), _f(b))
    return np.divide(a, b, out=np.zeros(np.shape(a)), where=b != 0.0)


def _smoothmin(a, b, c):
    h = np.maximum(c - np.abs(a - b), 0.0) / np.where(c != 0.0, c, 1.0)
    return np.where(c != 0.0, np.minimum(a, b) - h * h * h * c * (1.0 / 6.0), np.minimum(a, b))


def _wrap(value, lo, hi):
    span = hi - lo
    return np.where(span != 0.0, value - span * np.floor((value - lo) / np.where(span != 0.0, span, 1.0)), lo)


def _pingpong(a, b):
    period = b * 2.0
    frac = (a - b) / np.where(b != 0.0, period, 1.0)
    return np.where(b != 0.0, np.abs((frac - np.floor(frac)) * period - b), 0.0)


def _safe_pow(a, b):
    bad = (a < 0.0) & (b != np.floor(b))
    with np.errstate(all="ignore"):
        out = np.power(a, b)
    return np.where(bad | ~np.isfinite(out), 0.0, out)


def _safe_log(a, b):
    ok = (a > 0.0) & (b > 0.0) & (b != 1.0)
    with np.errstate(all="ignore"):
        out = np.log(np.where(ok, a, 1.0)) / np.log(np.where(ok, b, 2.0))
    return np.where(ok, out, 0.0)


def _fmod(a, b):
    with np.errstate(all="ignore"):
        out = np.fmod(a, np.where(b != 0.0, b, 1.0))
    return np.where(b != 0.0, out, 0.0)


MATH = {
    'ADD': lambda a, b, c: a + b, 'SUBTRACT': lambda a, b, c: a - b, 'MULTIPLY': lambda a, b, c: a * b,
    'DIVIDE': lambda a, b, c: _safe_div(a, b), 'MULTIPLY_ADD': lambda a, b, c: a * b + c,
    'POWER': lambda a, b, c: _safe_pow(a, b), 'LOGARITHM': lambda a, b, c: _safe_log(a, b),
    'SQRT': lambda a, b, c: np.sqrt(np.maximum(a, 0.0)),
    'INVERSE_SQRT': lambda a, b, c: np.where(a > 0.0, 1.0 / np.sqrt(np.where(a > 0.0, a, 1.0)), 0.0),
    'ABSOLUTE': lambda a, b, c: np.abs(a), 'EXPONENT': lambda a, b, c: np.exp(np.minimum(a, 709.0)),
    'MINIMUM': lambda a, b, c: np.minimum(a, b), 'MAXIMUM': lambda a, b, c: np.maximum(a, b),
    'LESS_THAN': lambda a, b, c: np.where(a < b, 1.0, 0.0), 'GREATER_THAN': lambda a, b, c: np.where(a > b, 1.0, 0.0),
    'SIGN': lambda a, b, c: np.sign(a),
    'COMPARE': lambda a, b, c: np.where(np.abs(a - b) <= np.maximum(c, 1e-5), 1.0, 0.0),
    'SMOOTH_MIN': lambda a, b, c: _smoothmin(a, b, c), 'SMOOTH_MAX': lambda a, b, c: -_smoothmin(-a, -b, c),
    'ROUND': lambda a, b, c: np.floor(a + 0.5), 'FLOOR': lambda a, b, c: np.floor(a),
    'CEIL': lambda a, b, c: np.ceil(a), 'TRUNC': lambda a, b, c: np.trunc(a),
    'FRACT': lambda a, b, c: a - np.floor(a), 'MODULO': lambda a, b, c: _fmod(a, b),
    'FLOORED_MODULO': lambda a, b, c: np.where(b != 0.0, a - np.floor(_safe_div(a, b)) * b, 0.0),
    'WRAP': lambda a, b, c: _wrap(a, c, b), 'SNAP': lambda a, b, c: np.floor(_safe_div(a, b)) * b,
    'PINGPONG': lambda a, b, c: _pingpong(a, b),
    'SINE': lambda a, b, c: np.sin(a), 'COSINE': lambda a, b, c: np.cos(a), 'TANGENT': lambda a, b, c: np.tan(a),
    'SINH': lambda a, b, c: np.sinh(np.clip(a, -709.0, 709.0)), 'COSH': lambda a, b, c: np.cosh(np.clip(a, -709.0, 709.0)),
    'TANH': lambda a, b, c: np.tanh(a),
    'ARCSINE': lambda a, b, c: np.arcsin(np.clip(a, -1.0, 1.0)),
    'ARCCOSINE': lambda a, b, c: np.arccos(np.clip(a, -1.0, 1.0)),
    'ARCTANGENT': lambda a, b, c: np.arctan(a), 'ARCTAN2': lambda a, b, c: np.arctan2(a, b),
    'RADIANS': lambda a, b, c: a * (np.pi / 180.0), 'DEGREES': lambda a, b, c: a * (180.0 / np.pi),
}


@kernel("math")
def math(ctx, a, b, c, operation, use_clamp):
    """Math node: one of MATH's operations, clamped to [0, 1] with use_clamp."""
    a, b, c = np.broadcast_arrays(_f(a), _f(b), _f(c))
    out = MATH[operation](a, b, c)
    out = np.where(np.isfinite(out), out, 0.0)
    return np.clip(out, 0.0, 1.0) if use_clamp else out


@kernel("invert")
def invert(ctx, fac, color):
    """Invert Color: lerp(c, 1 - c, fac)."""
    fac = lift(fac, 1, 3)
    color = _f(color)
    return color + fac * ((1.0 - color) - color)


@kernel("rgb_to_bw")
def rgb_to_bw(ctx, color):
    """RGB to BW: the luminance of the scene-linear colour (Rec.709 Y)."""
    return _f(color) @ np.array([0.2126, 0.7152, 0.0722])


def _euler_matrix(rotation):
    """Blender's XYZ Euler rotation matrix Rz Ry Rx for rotation (..., 3) radians: (..., 3, 3)."""
    rotation = _f(rotation)
    cx, cy, cz = np.cos(rotation[..., 0]), np.cos(rotation[..., 1]), np.cos(rotation[..., 2])
    sx, sy, sz = np.sin(rotation[..., 0]), np.sin(rotation[..., 1]), np.sin(rotation[..., 2])
    m = np.empty(rotation.shape[:-1] + (3, 3))
    m[..., 0, 0], m[..., 0, 1], m[..., 0, 2] = cy * cz, sy * sx * cz - cx * sz, sy * cx * cz + sx * sz
    m[..., 1, 0], m[..., 1, 1], m[..., 1, 2] = cy * sz, sy * sx * sz + cx * cz, sy * cx * sz - sx * cz
    m[..., 2, 0], m[..., 2, 1], m[..., 2, 2] = -sy, cy * sx, cy * cx
    return m


def _rotate(m, v):
    return np.einsum("...ij,...j->...i", m, v)


@kernel("mapping")
def mapping(ctx, vector, location, rotation, scale, vector_type):
    """Mapping node (POINT, TEXTURE, VECTOR, NORMAL) as Cycles' svm_mapping."""
    v, location, scale = _f(vector), _f(location), _f(scale)
    m = _euler_matrix(rotation)
    if vector_type == 'POINT':
        return _rotate(m, v * scale) + location
    if vector_type == 'TEXTURE':
        inv = np.swapaxes(m, -1, -2)
        return _safe_div(_rotate(inv, v - location), scale)
    if vector_type == 'VECTOR':
        return _rotate(m, v * scale)
    n = _rotate(m, _safe_div(v, scale))
    length = np.sqrt(np.sum(n * n, axis=-1, keepdims=True))
    return n / np.where(length > 0.0, length, 1.0)


def rgb_to_hsv(rgb):
    """Cycles' rgb_to_hsv: (..., 3) -> (h in [0, 1), s, v); grey gives h = s = 0."""
    rgb = _f(rgb)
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
    hsv = _f(hsv)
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
    'LIGHTEN': lambda t, tm, a, b: np.maximum(a, b * t),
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
    'DIVIDE': lambda t, tm, a, b: np.where(b != 0.0, tm * a + t * _safe_div(a, b), a),
    'HUE': lambda t, tm, a, b: _blend_hue(t, a, b, keep_saturation=True),
    'SATURATION': lambda t, tm, a, b: _blend_saturation(t, a, b, tm),
    'VALUE': lambda t, tm, a, b: _blend_value(t, a, b, tm),
    'COLOR': lambda t, tm, a, b: _blend_hue(t, a, b, keep_saturation=False),
}


@kernel("mix.color")
def mix_color(ctx, fac, a, b, blend_type, clamp_factor, clamp_result):
    """Mix node (Color) and the legacy MixRGB: Cycles' svm_mix blend modes, factor and result clamps."""
    t = _f(fac)
    if clamp_factor:
        t = np.clip(t, 0.0, 1.0)
    a, b = _f(a), _f(b)
    t = t[..., None] * np.ones(3)
    t, a, b = np.broadcast_arrays(t, a, b)
    out = BLEND[blend_type](t, 1.0 - t, a, b)
    return np.clip(out, 0.0, 1.0) if clamp_result else out


@kernel("mix.value")
def mix_value(ctx, fac, a, b, clamp_factor, wf=1, wv=1):
    """Mix node (Float, Vector): a + t (b - a); a vector factor mixes per component (Non-Uniform)."""
    t = _f(fac)
    if clamp_factor:
        t = np.clip(t, 0.0, 1.0)
    t = lift(t, wf, wv)
    a, b = _f(a), _f(b)
    return a + t * (b - a)


@kernel("separate_hsv")
def separate_hsv(ctx, color):
    return rgb_to_hsv(color)


@kernel("combine_hsv")
def combine_hsv(ctx, hsv):
    return hsv_to_rgb(hsv)
