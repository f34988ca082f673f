"""Shader values as expressions: a constant, or an array operation over the hits of a material (folded at export).

A socket's value is either a constant (a float64 scalar for a float socket, a (3,) array for a colour or a vector)
or an ``Expr``: an operation named in KERNELS applied to other values. ``apply`` folds an operation whose
arguments are all constants into its constant result, computed by the very kernel that would run per hit, so an
untextured material reduces to the constants it had before the node evaluator existed, and only what varies over a
surface is left to run at render time ("model only what a scene requires").

Kernels take their arguments broadcast along a leading axis: a float is (N,) per hit or () folded, a colour or
vector (N, 3) or (3,). ``ctx`` is the nodes.context.HitContext of the hits (None while folding: input kernels,
which read the hit, are never folded).
"""
import numpy as np

from ..vec import LUMINANCE

KERNELS = {}        # op name -> (function, reads_hit)


def kernel(name, reads_hit=False):
    """Register ``function(ctx, *args, **attrs)`` as the kernel of operation ``name``."""
    def register(function):
        if name in KERNELS:
            raise ValueError(f"kernel {name!r} registered twice")
        KERNELS[name] = (function, reads_hit)
        return function
    return register


class Expr:
    """One operation of a shader program: ``op`` over ``args`` (Expr or constants), ``width`` 1 or 3 channels."""
    __slots__ = ("op", "args", "attrs", "width")

    def __init__(self, op, args, attrs, width):
        self.op, self.args, self.attrs, self.width = op, tuple(args), attrs, width

    def __repr__(self):
        return f"Expr({self.op}, width={self.width})"


def is_const(value):
    return not isinstance(value, Expr)


def const(value, width):
    """A constant of ``width`` channels (float64): a scalar for 1, a (width,) array otherwise (3: colours and
    vectors; 4: an image lookup's RGBA before it is split)."""
    a = np.asarray(value, np.float64)
    if width == 1:
        return np.float64(a.reshape(-1)[0]) if a.ndim else np.float64(a)
    return np.broadcast_to(a.reshape(-1)[:width] if a.ndim else a, (width,)).astype(np.float64)


def width_of(value):
    if isinstance(value, Expr):
        return value.width
    return 1 if np.ndim(value) == 0 else int(np.shape(value)[-1])


def apply(op, *args, width=1, **attrs):
    """``op`` applied to ``args``: folded to a constant when no argument varies over the surface."""
    function, reads_hit = KERNELS[op]
    if not reads_hit and all(is_const(a) for a in args):
        return const(function(None, *args, **attrs), width)
    return Expr(op, args, attrs, width)


@kernel("channel")
def _channel(ctx, value, index):
    return np.asarray(value)[..., index]


@kernel("rgb_of")
def _rgb_of(ctx, value):
    return np.asarray(value)[..., :3]


def channel(value, index):
    return apply("channel", value, index=index)


def rgb_of(value):
    """The first three channels of an RGBA value."""
    return apply("rgb_of", value, width=3)


@kernel("combine", )
def _combine(ctx, x, y, z):
    x, y, z = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64), np.asarray(z, np.float64))
    return np.stack([x, y, z], axis=-1)


def combine(x, y, z):
    return apply("combine", x, y, z, width=3)


@kernel("float_to_color")
def _float_to_color(ctx, x):
    x = np.asarray(x, np.float64)
    return np.repeat(x[..., None], 3, axis=-1)




@kernel("color_to_float")
def _color_to_float(ctx, c):
    """Blender's implicit colour -> float conversion: the scene-linear luminance (Rec.709 Y)."""
    return np.asarray(c) @ LUMINANCE


@kernel("vector_to_float")
def _vector_to_float(ctx, v):
    """Blender's implicit vector -> float conversion: the average of the components."""
    v = np.asarray(v)
    return (v[..., 0] + v[..., 1] + v[..., 2]) * (1.0 / 3.0)


def as_float(value, kind="COLOR"):
    """A float from a value of any width (a colour by luminance, a vector by its mean, as Blender converts)."""
    if width_of(value) == 1:
        return value
    return apply("color_to_float" if kind == "COLOR" else "vector_to_float", value)


def as_color(value):
    """A 3-channel value from a float (grey) or a 3-channel value."""
    if width_of(value) == 3:
        return value
    return apply("float_to_color", value, width=3)


# Arithmetic the closure algebra needs (materials mix lobes by weights that textures may drive).

def lift(x, w, out):
    """A float value (w = 1) broadcast against 3-channel ones (out = 3): x[..., None]."""
    x = np.asarray(x, np.float64)
    return x[..., None] if w == 1 and out == 3 else x


@kernel("mul")
def _mul(ctx, a, b, wa=1, wb=1):
    out = max(wa, wb)
    return lift(a, wa, out) * lift(b, wb, out)


@kernel("add")
def _add(ctx, a, b, wa=1, wb=1):
    out = max(wa, wb)
    return lift(a, wa, out) + lift(b, wb, out)


@kernel("sub")
def _sub(ctx, a, b, wa=1, wb=1):
    out = max(wa, wb)
    return lift(a, wa, out) - lift(b, wb, out)


@kernel("clip")
def _clip(ctx, a, lo, hi):
    return np.clip(np.nan_to_num(np.asarray(a, np.float64), nan=lo, posinf=hi, neginf=lo), lo, hi)


@kernel("max0")
def _max0(ctx, a):
    return np.maximum(np.nan_to_num(np.asarray(a, np.float64), nan=0.0, posinf=0.0), 0.0)


@kernel("weighted_mean")
def _weighted_mean(ctx, wa, a, wb, b):
    """(wa a + wb b) / (wa + wb), or max(a, b) where both weights are 0 (two lobes of a kind merged)."""
    wa, wb, a, b = (np.asarray(x, np.float64) for x in (wa, wb, a, b))
    total = wa + wb
    return np.where(total > 0.0, (wa * a + wb * b) / np.where(total > 0.0, total, 1.0), np.maximum(a, b))


def _binary(op, a, b):
    wa, wb = width_of(a), width_of(b)
    return apply(op, a, b, wa=wa, wb=wb, width=max(wa, wb))


def mul(a, b):
    return _binary("mul", a, b)


def add(a, b):
    return _binary("add", a, b)


def sub(a, b):
    return _binary("sub", a, b)


def clip(a, lo, hi):
    return apply("clip", a, lo=lo, hi=hi, width=width_of(a))
