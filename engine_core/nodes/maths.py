"""Arithmetic kernels with Cycles' semantics (svm_math_util.h, svm_mapping.h, svm_map_range.h, svm_clamp.h):
Math, Vector Math, Mapping, Map Range and Clamp, over arrays.

Floats are (N,) (or () folded), vectors (N, 3) (or (3,)). "Safe" operations return 0 where Cycles' do (division
by 0, the square root of a negative number, ...), so a texture never puts NaN into a BSDF; colour.py shares them.
"""
import numpy as np

from .expr import kernel


def f64(x):
    """x as a float64 array (a scalar as a 0-d array)."""
    return np.asarray(x, np.float64)


def safe_div(a, b):
    """a / b broadcast, 0 where b = 0 (Cycles' safe_divide)."""
    a, b = np.broadcast_arrays(f64(a), f64(b))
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
    'DIVIDE': lambda a, b, c: safe_div(a, b), 'MULTIPLY_ADD': lambda a, b, c: a * b + c,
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
    'FLOORED_MODULO': lambda a, b, c: np.where(b != 0.0, a - np.floor(safe_div(a, b)) * b, 0.0),
    'WRAP': lambda a, b, c: _wrap(a, c, b), 'SNAP': lambda a, b, c: np.floor(safe_div(a, b)) * b,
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
    a, b, c = np.broadcast_arrays(f64(a), f64(b), f64(c))
    with np.errstate(all="ignore"):        # inf / NaN intermediates become 0 below, as a texture's bad texel would
        out = MATH[operation](a, b, c)
    out = np.where(np.isfinite(out), out, 0.0)
    return np.clip(out, 0.0, 1.0) if use_clamp else out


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
    eta = f64(eta)
    k = 1.0 - eta * eta * (1.0 - d * d)
    out = eta[..., None] * a - (eta * d + np.sqrt(np.maximum(k, 0.0)))[..., None] * n
    return np.where((k < 0.0)[..., None], 0.0, out)


def _faceforward(a, b, c):
    """faceforward(N = a, I = b, Nref = c): a where dot(c, b) < 0, else -a."""
    return np.where((_dot(c, b) < 0.0)[..., None], a, -a)


VECTOR_MATH = {
    'ADD': lambda a, b, c, s: a + b, 'SUBTRACT': lambda a, b, c, s: a - b,
    'MULTIPLY': lambda a, b, c, s: a * b, 'DIVIDE': lambda a, b, c, s: safe_div(a, b),
    'MULTIPLY_ADD': lambda a, b, c, s: a * b + c, 'CROSS_PRODUCT': lambda a, b, c, s: np.cross(a, b),
    'PROJECT': lambda a, b, c, s: _project(a, b), 'REFLECT': lambda a, b, c, s: _reflect(a, b),
    'REFRACT': lambda a, b, c, s: _refract(a, b, s), 'FACEFORWARD': lambda a, b, c, s: _faceforward(a, b, c),
    'SCALE': lambda a, b, c, s: a * f64(s)[..., None], 'NORMALIZE': lambda a, b, c, s: _safe_normalize(a),
    'ABSOLUTE': lambda a, b, c, s: np.abs(a), 'POWER': lambda a, b, c, s: _safe_pow(a, b),
    'SIGN': lambda a, b, c, s: np.sign(a), 'MINIMUM': lambda a, b, c, s: np.minimum(a, b),
    'MAXIMUM': lambda a, b, c, s: np.maximum(a, b), 'ROUND': lambda a, b, c, s: np.floor(a + 0.5),
    'FLOOR': lambda a, b, c, s: np.floor(a), 'CEIL': lambda a, b, c, s: np.ceil(a),
    'FRACTION': lambda a, b, c, s: a - np.floor(a), 'MODULO': lambda a, b, c, s: _fmod(a, b),
    'WRAP': lambda a, b, c, s: _wrap(a, c, b), 'SNAP': lambda a, b, c, s: np.floor(safe_div(a, b)) * b,
    'SINE': lambda a, b, c, s: np.sin(a), 'COSINE': lambda a, b, c, s: np.cos(a),
    'TANGENT': lambda a, b, c, s: np.tan(a),
}
VECTOR_MATH_VALUE = {
    'DOT_PRODUCT': lambda a, b: _dot(a, b), 'DISTANCE': lambda a, b: _length(a - b),
    'LENGTH': lambda a, b: _length(a),
}


def _vector_args(a, b, c, scale):
    a, b, c = np.broadcast_arrays(f64(a), f64(b), f64(c))
    return a, b, c, f64(scale)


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
    a, b = np.broadcast_arrays(f64(a), f64(b))
    if operation not in VECTOR_MATH_VALUE:
        return np.zeros(a.shape[:-1])
    return VECTOR_MATH_VALUE[operation](a, b)


# --- Mapping (svm_mapping.h) ------------------------------------------------------------------------------------

def _euler_matrix(rotation):
    """Blender's XYZ Euler rotation matrix Rz Ry Rx for rotation (..., 3) radians: (..., 3, 3)."""
    rotation = f64(rotation)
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
    v, location, scale = f64(vector), f64(location), f64(scale)
    m = _euler_matrix(rotation)
    if vector_type == 'POINT':
        return _rotate(m, v * scale) + location
    if vector_type == 'TEXTURE':
        inv = np.swapaxes(m, -1, -2)
        return safe_div(_rotate(inv, v - location), scale)
    if vector_type == 'VECTOR':
        return _rotate(m, v * scale)
    n = _rotate(m, safe_div(v, scale))
    length = np.sqrt(np.sum(n * n, axis=-1, keepdims=True))
    return n / np.where(length > 0.0, length, 1.0)


# --- Map Range, Clamp (svm_map_range.h, svm_clamp.h) ---------------------------------------------------------------

def _smoothstep(e0, e1, x):
    """Cycles' smoothstep: 0 below e0, 1 from e1 on, t^2 (3 - 2t) between, t = (x - e0) / (e1 - e0)."""
    span = e1 - e0
    t = (x - e0) / np.where(span != 0.0, span, 1.0)
    return np.where(x < e0, 0.0, np.where(x >= e1, 1.0, t * t * (3.0 - 2.0 * t)))


def _smootherstep(e0, e1, x):
    """Cycles' smootherstep: t^3 (t (6t - 15) + 10), t = clamp((x - e0) / (e1 - e0), 0, 1) (safe division)."""
    t = np.clip(safe_div(x - e0, e1 - e0), 0.0, 1.0)
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


@kernel("map_range")
def map_range(ctx, value, from_min, from_max, to_min, to_max, steps, interpolation, clamp):
    """Map Range node (Float and, per component, Vector): to_min + f (to_max - to_min) with f the position of value
    in [from_min, from_max] (LINEAR), quantised to floor(f (steps + 1)) / steps (STEPPED; 0 for steps <= 0),
    smoothstep / smootherstep of value between the edges (SMOOTHSTEP / SMOOTHERSTEP; reversed edges give
    1 - the step between them). ``clamp`` keeps LINEAR and STEPPED results between to_min and to_max."""
    value, from_min, from_max, to_min, to_max, steps = np.broadcast_arrays(
        *(f64(x) for x in (value, from_min, from_max, to_min, to_max, steps)))
    if interpolation in {'LINEAR', 'STEPPED'}:
        factor = safe_div(value - from_min, from_max - from_min)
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
    value, lo, hi = np.broadcast_arrays(f64(value), f64(lo), f64(hi))
    if clamp_type == 'RANGE':
        lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
    return np.minimum(np.maximum(value, lo), hi)
