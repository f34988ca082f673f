"""Converter and colour kernels with Cycles' semantics (svm math_util, color_util, mapping, map_range, ramp, hsv,
gamma, brightness, blackbody, wavelength), over arrays.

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
    'SINH': lambda a, b, c: np.sinh(np.clip(a, -709.0, 709.0)),
    'COSH': lambda a, b, c: np.cosh(np.clip(a, -709.0, 709.0)),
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
    with np.errstate(all="ignore"):        # inf / NaN intermediates become 0 below, as a texture's bad texel would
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


# --- Vector Math (svm_math_util.h: svm_math_vector) --------------------------------------------------------------

def _dot(a, b):
    return np.sum(a * b, axis=-1)


def _length(a):
    return np.sqrt(_dot(a, a))


def _safe_normalize(a):
    """a / |a|, or a itself where |a| = 0 (Cycles' safe_normalize)."""
    n = _length(a)[..., None]
    return np.where(n != 0.0, a / np.where(n != 0.0, n, 1.0), a)


def _project(a, b):
    bb = _dot(b, b)[..., None]
    return np.where(bb != 0.0, b * (_dot(a, b)[..., None] / np.where(bb != 0.0, bb, 1.0)), 0.0)


def _reflect(a, b):
    n = _safe_normalize(b)
    return a - 2.0 * _dot(n, a)[..., None] * n


def _refract(a, b, eta):
    """refract(I = a, N = normalize(b), eta): 0 under total internal reflection."""
    n = _safe_normalize(b)
    d = _dot(n, a)
    eta = _f(eta)
    k = 1.0 - eta * eta * (1.0 - d * d)
    out = eta[..., None] * a - (eta * d + np.sqrt(np.maximum(k, 0.0)))[..., None] * n
    return np.where((k < 0.0)[..., None], 0.0, out)


def _faceforward(a, b, c):
    """faceforward(N = a, I = b, Nref = c): a where dot(c, b) < 0, else -a."""
    return np.where((_dot(c, b) < 0.0)[..., None], a, -a)


def _vector_pow(a, b):
    return _safe_pow(a, b)


VECTOR_MATH = {
    'ADD': lambda a, b, c, s: a + b, 'SUBTRACT': lambda a, b, c, s: a - b,
    'MULTIPLY': lambda a, b, c, s: a * b, 'DIVIDE': lambda a, b, c, s: _safe_div(a, b),
    'MULTIPLY_ADD': lambda a, b, c, s: a * b + c, 'CROSS_PRODUCT': lambda a, b, c, s: np.cross(a, b),
    'PROJECT': lambda a, b, c, s: _project(a, b), 'REFLECT': lambda a, b, c, s: _reflect(a, b),
    'REFRACT': lambda a, b, c, s: _refract(a, b, s), 'FACEFORWARD': lambda a, b, c, s: _faceforward(a, b, c),
    'SCALE': lambda a, b, c, s: a * _f(s)[..., None], 'NORMALIZE': lambda a, b, c, s: _safe_normalize(a),
    'ABSOLUTE': lambda a, b, c, s: np.abs(a), 'POWER': lambda a, b, c, s: _vector_pow(a, b),
    'SIGN': lambda a, b, c, s: np.sign(a), 'MINIMUM': lambda a, b, c, s: np.minimum(a, b),
    'MAXIMUM': lambda a, b, c, s: np.maximum(a, b), 'ROUND': lambda a, b, c, s: np.floor(a + 0.5),
    'FLOOR': lambda a, b, c, s: np.floor(a), 'CEIL': lambda a, b, c, s: np.ceil(a),
    'FRACTION': lambda a, b, c, s: a - np.floor(a), 'MODULO': lambda a, b, c, s: _fmod(a, b),
    'WRAP': lambda a, b, c, s: _wrap(a, c, b), 'SNAP': lambda a, b, c, s: np.floor(_safe_div(a, b)) * b,
    'SINE': lambda a, b, c, s: np.sin(a), 'COSINE': lambda a, b, c, s: np.cos(a),
    'TANGENT': lambda a, b, c, s: np.tan(a),
}
VECTOR_MATH_VALUE = {
    'DOT_PRODUCT': lambda a, b: _dot(a, b), 'DISTANCE': lambda a, b: _length(a - b),
    'LENGTH': lambda a, b: _length(a),
}


def _vector_args(a, b, c, scale):
    a, b, c = np.broadcast_arrays(_f(a), _f(b), _f(c))
    return a, b, c, _f(scale)


@kernel("vector_math")
def vector_math(ctx, a, b, c, scale, operation):
    """Vector Math node, Vector output: VECTOR_MATH's operation per component (safe division, modulo, power and
    normalisation give 0 / the input where Cycles' do); (0, 0, 0) for the operations whose result is a Value."""
    a, b, c, scale = _vector_args(a, b, c, scale)
    if operation in VECTOR_MATH_VALUE:
        return np.zeros(a.shape)
    with np.errstate(all="ignore"):
        out = VECTOR_MATH[operation](a, b, c, scale)
    out = np.broadcast_to(out, a.shape)
    return np.where(np.isfinite(out), out, 0.0)


@kernel("vector_math.value")
def vector_math_value(ctx, a, b, operation):
    """Vector Math node, Value output: a . b (Dot Product), |a - b| (Distance), |a| (Length); 0 otherwise."""
    a, b = np.broadcast_arrays(_f(a), _f(b))
    if operation not in VECTOR_MATH_VALUE:
        return np.zeros(a.shape[:-1])
    return VECTOR_MATH_VALUE[operation](a, b)


# --- Map Range, Clamp (svm_map_range.h, svm_clamp.h) ---------------------------------------------------------------

def _smoothstep(e0, e1, x):
    """Cycles' smoothstep: 0 below e0, 1 from e1 on, t^2 (3 - 2t) between, t = (x - e0) / (e1 - e0)."""
    span = e1 - e0
    t = (x - e0) / np.where(span != 0.0, span, 1.0)
    return np.where(x < e0, 0.0, np.where(x >= e1, 1.0, t * t * (3.0 - 2.0 * t)))


def _smootherstep(e0, e1, x):
    """Cycles' smootherstep: t^3 (t (6t - 15) + 10), t = clamp((x - e0) / (e1 - e0), 0, 1) (safe division)."""
    t = np.clip(_safe_div(x - e0, e1 - e0), 0.0, 1.0)
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


@kernel("map_range")
def map_range(ctx, value, from_min, from_max, to_min, to_max, steps, interpolation, clamp):
    """Map Range node (Float and, per component, Vector): to_min + f (to_max - to_min) with f the position of value
    in [from_min, from_max] (LINEAR), quantised to floor(f (steps + 1)) / steps (STEPPED; 0 for steps <= 0),
    smoothstep / smootherstep of value between the edges (SMOOTHSTEP / SMOOTHERSTEP; reversed edges give
    1 - the step between them). ``clamp`` keeps LINEAR and STEPPED results between to_min and to_max."""
    value, from_min, from_max, to_min, to_max, steps = np.broadcast_arrays(
        *(_f(x) for x in (value, from_min, from_max, to_min, to_max, steps)))
    if interpolation in {'LINEAR', 'STEPPED'}:
        factor = _safe_div(value - from_min, from_max - from_min)
        if interpolation == 'STEPPED':
            factor = np.where(steps > 0.0, np.floor(factor * (steps + 1.0)) / np.where(steps > 0.0, steps, 1.0), 0.0)
    else:
        step = _smoothstep if interpolation == 'SMOOTHSTEP' else _smootherstep
        factor = np.where(from_min > from_max, 1.0 - step(from_max, from_min, value),
                          step(from_min, from_max, value))
    out = to_min + factor * (to_max - to_min)
    if clamp and interpolation in {'LINEAR', 'STEPPED'}:
        out = np.clip(out, np.minimum(to_min, to_max), np.maximum(to_min, to_max))
    return np.where(np.isfinite(out), out, 0.0)


@kernel("clamp")
def clamp_node(ctx, value, lo, hi, clamp_type):
    """Clamp node: min(max(value, lo), hi) (MINMAX); RANGE swaps lo and hi where lo > hi."""
    value, lo, hi = np.broadcast_arrays(_f(value), _f(lo), _f(hi))
    if clamp_type == 'RANGE':
        lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
    return np.minimum(np.maximum(value, lo), hi)


# --- Color Ramp, curves (svm_ramp.h: tables baked at export) ------------------------------------------------------

def ramp_lookup(table, f, interpolate, extrapolate):
    """Cycles' rgb_ramp_lookup over a table (K, C) sampled at i / (K - 1): f in [0, 1] picks entry floor(f (K - 1))
    (and lerps to the next with ``interpolate``); outside [0, 1], ``extrapolate`` continues the end segment's
    slope, else f is clamped. f (N,) -> (N, C)."""
    table = _f(table)
    k = len(table)
    f = np.nan_to_num(_f(f), nan=0.0)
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
    color = _f(color)
    rel = (color - min_x) / (max_x - min_x)
    mapped = np.stack([ramp_lookup(table[:, i:i + 1], rel[..., i], True, extrapolate)[..., 0] for i in range(3)],
                      axis=-1)
    fac = lift(fac, 1, 3)
    return (1.0 - fac) * color + fac * mapped


@kernel("curves.float")
def curves_float(ctx, fac, value, table, min_x, max_x, extrapolate):
    """Float Curve: value through the curve baked in ``table`` (K,) over [min_x, max_x] (outside as RGB Curves),
    mixed with the input by fac."""
    value, fac = _f(value), _f(fac)
    mapped = ramp_lookup(_f(table)[:, None], (value - min_x) / (max_x - min_x), True, extrapolate)[..., 0]
    return (1.0 - fac) * value + fac * mapped


# --- Colour adjustments (svm_hsv.h, svm_gamma.h, svm_brightness.h) ------------------------------------------------

@kernel("hue_sat")
def hue_sat(ctx, hue, saturation, value, fac, color):
    """Hue/Saturation/Value: in HSV, h -> fract(h + hue + 0.5), s -> clamp(s saturation, 0, 1), v -> v value;
    mixed with the input by fac and clamped at 0 (a negative value never reaches a BSDF)."""
    color = _f(color)
    hsv = rgb_to_hsv(color)
    hue, saturation, value, fac = (_f(x) for x in (hue, saturation, value, fac))
    h = hsv[..., 0] + hue + 0.5
    hsv = np.stack(np.broadcast_arrays(h - np.floor(h), np.clip(hsv[..., 1] * saturation, 0.0, 1.0),
                                       hsv[..., 2] * value), axis=-1)
    fac = lift(fac, 1, 3)
    return np.maximum(fac * hsv_to_rgb(hsv) + (1.0 - fac) * color, 0.0)


@kernel("gamma")
def gamma(ctx, color, exponent):
    """Gamma node: c^gamma per positive channel (others unchanged); gamma = 0 gives white."""
    color, exponent = _f(color), lift(exponent, 1, 3)
    color, exponent = np.broadcast_arrays(color, exponent)
    with np.errstate(all="ignore"):
        out = np.where(color > 0.0, np.power(np.where(color > 0.0, color, 1.0), exponent), color)
    out = np.where(exponent == 0.0, 1.0, out)
    return np.where(np.isfinite(out), out, 0.0)


@kernel("bright_contrast")
def bright_contrast(ctx, color, bright, contrast):
    """Bright/Contrast: max((1 + contrast) c + bright - contrast / 2, 0) per channel."""
    bright, contrast = lift(bright, 1, 3), lift(contrast, 1, 3)
    return np.maximum((1.0 + contrast) * _f(color) + bright - 0.5 * contrast, 0.0)


# --- HSL (Cycles' color_util rgb_to_hsl / hsl_to_rgb) --------------------------------------------------------------

def rgb_to_hsl(rgb):
    """(..., 3) rgb -> (h in [0, 1), s, l); l = min(1, (max + min) / 2), grey gives h = s = 0."""
    rgb = _f(rgb)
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
    hsl = _f(hsl)
    h, s, l = hsl[..., 0], hsl[..., 1], hsl[..., 2]
    nr = np.clip(np.abs(h * 6.0 - 3.0) - 1.0, 0.0, 1.0)
    ng = np.clip(2.0 - np.abs(h * 6.0 - 2.0), 0.0, 1.0)
    nb = np.clip(2.0 - np.abs(h * 6.0 - 4.0), 0.0, 1.0)
    chroma = (1.0 - np.abs(2.0 * l - 1.0)) * s
    return np.stack([(nr - 0.5) * chroma + l, (ng - 0.5) * chroma + l, (nb - 0.5) * chroma + l], axis=-1)


@kernel("separate_hsl")
def separate_hsl(ctx, color):
    """Separate Color (HSL): Cycles' rgb_to_hsl."""
    return rgb_to_hsl(color)


@kernel("combine_hsl")
def combine_hsl(ctx, hsl):
    """Combine Color (HSL): Cycles' hsl_to_rgb."""
    return hsl_to_rgb(hsl)


# --- Blackbody, Wavelength (svm_blackbody.h, svm_wavelength.h) ----------------------------------------------------

# CIE 1931 2-degree colour matching functions x, y, z at 380, 385, ..., 780 nm (the CIE's published table)
_CIE_1931 = np.array("""
    0.001368 3.9e-05 0.00645 0.002236 6.4e-05 0.01055 0.004243 0.00012 0.02005 0.00765 0.000217 0.03621 0.01431
    0.000396 0.06785 0.02319 0.00064 0.1102 0.04351 0.00121 0.2074 0.07763 0.00218 0.3713 0.13438 0.004 0.6456
    0.21477 0.0073 1.03905 0.2839 0.0116 1.3856 0.3285 0.01684 1.62296 0.34828 0.023 1.74706 0.34806 0.0298 1.7826
    0.3362 0.038 1.77211 0.3187 0.048 1.7441 0.2908 0.06 1.6692 0.2511 0.0739 1.5281 0.19536 0.09098 1.28764 0.1421
    0.1126 1.0419 0.09564 0.13902 0.81295 0.05795 0.1693 0.6162 0.03201 0.20802 0.46518 0.0147 0.2586 0.3533 0.0049
    0.323 0.272 0.0024 0.4073 0.2123 0.0093 0.503 0.1582 0.0291 0.6082 0.1117 0.06327 0.71 0.07825 0.1096 0.7932
    0.05725 0.1655 0.862 0.04216 0.22575 0.91485 0.02984 0.2904 0.954 0.0203 0.3597 0.9803 0.0134 0.43345 0.99495
    0.00875 0.51205 1 0.00575 0.5945 0.995 0.0039 0.6784 0.9786 0.00275 0.7621 0.952 0.0021 0.8425 0.9154 0.0018
    0.9163 0.87 0.00165 0.9786 0.8163 0.0014 1.0263 0.757 0.0011 1.0567 0.6949 0.001 1.0622 0.631 0.0008 1.0456
    0.5668 0.0006 1.0026 0.503 0.00034 0.9384 0.4412 0.00024 0.85445 0.381 0.00019 0.7514 0.321 0.0001 0.6424 0.265
    5e-05 0.5419 0.217 3e-05 0.4479 0.175 2e-05 0.3608 0.1382 1e-05 0.2835 0.107 2.11758e-22 0.2187 0.0816 0 0.1649
    0.061 0 0.1212 0.04458 0 0.0874 0.032 0 0.0636 0.0232 0 0.04677 0.017 0 0.0329 0.01192 0 0.0227 0.00821 0
    0.01584 0.005723 0 0.0113592 0.004102 0 0.00811092 0.002929 0 0.00579035 0.002091 0 0.00410946 0.001484 0
    0.00289933 0.001047 0 0.00204919 0.00074 0 0.00143997 0.00052 0 0.000999949 0.0003611 0 0.000690079 0.0002492 0
    0.000476021 0.0001719 0 0.000332301 0.00012 0 0.000234826 8.48e-05 0 0.000166151 6e-05 0 0.000117413 4.24e-05 0
    8.30753e-05 3e-05 0 5.87065e-05 2.12e-05 0 4.15099e-05 1.499e-05 0
""".split(), np.float64).reshape(81, 3)
_CIE_NM = np.arange(380.0, 781.0, 5.0)

# Rec.709 / sRGB primaries with the D65 white: XYZ -> linear Rec.709, applied to the CIE tristimulus values without
# a chromatic adaptation (what Cycles' Blackbody and Wavelength give, measured against its renders: the E-to-D65
# Bradford adaptation moves the colours by up to 0.2)
XYZ_TO_REC709 = np.array([[3.2409699, -1.5373832, -0.4986108],
                               [-0.9692436, 1.8759675, 0.0415551],
                               [0.0556301, -0.2039770, 1.0569715]])


def _blackbody_table(mireds):
    """Linear Rec.709 of Planck's spectrum at temperatures 1e6 / mireds (K), luminance (Y) 1."""
    lam = _CIE_NM * 1e-9
    t = 1e6 / mireds
    with np.errstate(over="ignore"):
        planck = lam ** -5.0 / np.expm1(1.4387769e-2 / (lam[None, :] * t[:, None]))     # (T, 81), a common scale
    xyz = planck @ _CIE_1931
    return (xyz / xyz[:, 1:2]) @ XYZ_TO_REC709.T


_BB_MIREDS = np.linspace(1e6 / 12000.0, 1e6 / 800.0, 1024)
_BB_TABLE = _blackbody_table(_BB_MIREDS)


@kernel("blackbody")
def blackbody(ctx, temperature):
    """Blackbody node: the colour of a black body at ``temperature`` K (clamped to Cycles' 800..12000 K) in linear
    Rec.709, normalised to luminance 1 and clamped at 0; Planck's law integrated against the CIE 1931 observer,
    tabulated on 1024 steps of 1/T and interpolated linearly (absolute error < 1e-5)."""
    t = np.clip(np.nan_to_num(_f(temperature), nan=6500.0), 800.0, 12000.0)
    m = 1e6 / t
    rgb = np.stack([np.interp(m, _BB_MIREDS, _BB_TABLE[:, i]) for i in range(3)], axis=-1)
    return np.maximum(rgb, 0.0)


@kernel("wavelength")
def wavelength(ctx, nm):
    """Wavelength node: the CIE 1931 colour of monochromatic light of ``nm`` nanometres (the 5 nm table
    interpolated linearly, black outside 380..780 nm) in linear Rec.709, divided by 2.52 (Cycles' scale, about 1
    at its brightest) and clamped at 0."""
    nm = np.nan_to_num(_f(nm), nan=0.0)
    xyz = np.stack([np.interp(nm, _CIE_NM, _CIE_1931[:, i], left=0.0, right=0.0) for i in range(3)], axis=-1)
    return np.maximum(xyz @ XYZ_TO_REC709.T / 2.52, 0.0)
