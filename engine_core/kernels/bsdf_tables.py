"""The tabulated parts of the Principled BSDF per row: Multiscatter GGX albedos (bsdfs/albedo.py) and the sheen's LTC
table (bsdfs/sheen.py), as compiled lookups into the very arrays the NumPy modules load (``table_arrays``).

Every lookup is the NumPy one's arithmetic in the same order (uniform grids, linear interpolation, clamped ends):

    E(mu, r)            single-scattering GGX albedo, F = 1                       ggx_albedo
    E_avg(r)            2 ∫ E mu dmu                                              ggx_albedo_avg
    E_F(mu, r, F0)      reflection albedo with a dielectric Fresnel               dielectric_albedo
    E_glass(mu, r, e)   R + T of rough glass (energy form), both sides            glass_albedo
    F_avg(F0)           2 ∫ F mu dmu                                              fresnel_avg
    s = 1 + F_ms (1 - E) / E,  F_ms = F_avg E_avg / (1 - F_avg (1 - E_avg))       multiscatter_scale
    (a, b, A)(mu, r)    the sheen lobe's LTC parameters and albedo                sheen_lookup

mu = cos θo, r = sqrt(alpha) (sheen: Blender's sheen roughness), all dimensionless; no pdf here.

The compiled lookups read one flat float64 array (``packed_tables``), compiled into the kernels as a constant
(``_TAB``; the kernels' cache key covers the .npz files, kernels/__init__.py): no call hands the tables on, so no
call counts references on them, and the offsets fold to constants. Layout: a header of HEADER slots, four per
table (the offset of its first value, then its shape, unused dimensions 1), then each table's values in C order.
The values and the interpolation arithmetic are those of the N-d arrays of ``table_arrays``, so lookups are bit for
bit the same.
"""
import math

import numpy as np

from ..bsdfs import albedo as _albedo
from ..bsdfs import sheen as _sheen
from .jit import kernel

SQRT_F0_MAX = math.sqrt(0.98)                    # the F0 axis ends at 0.98 (albedo._f0_coord)
GLASS_SQRT_F0_MAX = _albedo.GLASS_SQRT_F0_MAX    # the glass table's last column: eta = 3
SHEEN_R_MIN = _sheen.R_MIN


def table_arrays():
    """The tables as C-contiguous float64 arrays {name: array}, loaded by the NumPy modules (one source of data).
    E_glass (mu, r, F0, side) is split by side: ``glass_E_out`` entering the denser medium, ``glass_E_in`` leaving."""
    t, s = _albedo._tables(), _sheen._tables()
    c = np.ascontiguousarray
    return dict(ggx_E=c(t["E"]), ggx_E_avg=c(t["E_avg"]), ggx_E_F=c(t["E_F"]), glass_E_out=c(t["E_glass"][..., 0]),
                glass_E_in=c(t["E_glass"][..., 1]), ggx_F_avg=c(t["F_avg"]), sheen_a=c(s["a"]), sheen_b=c(s["b"]),
                sheen_A=c(s["albedo"]))


# table ids in the packed array's header (slot 4 id: offset, 4 id + 1 .. 4 id + 3: shape)
TABLE_NAMES = ("ggx_E", "ggx_E_avg", "ggx_E_F", "glass_E_out", "glass_E_in", "ggx_F_avg", "sheen_a", "sheen_b",
               "sheen_A")
GGX_E, GGX_E_AVG, GGX_E_F, GLASS_E_OUT, GLASS_E_IN, GGX_F_AVG, SHEEN_TA, SHEEN_TB, SHEEN_TALBEDO = range(9)
HEADER = 4 * len(TABLE_NAMES)
_PACKED = {}


def packed_tables():
    """The tables of ``table_arrays`` as one flat float64 array: header (offset, n0, n1, n2 per table), then values."""
    if "tab" not in _PACKED:
        arrays = table_arrays()
        header, parts, offset = np.zeros(HEADER), [], HEADER
        for t, name in enumerate(TABLE_NAMES):
            a = arrays[name]
            assert a.ndim <= 3
            shape = a.shape + (1,) * (3 - a.ndim)
            header[4 * t:4 * t + 4] = (offset,) + shape
            parts.append(a.ravel())
            offset += a.size
        tab = np.concatenate([header] + parts)
        tab.setflags(write=False)
        _PACKED["tab"] = tab
    return _PACKED["tab"]


@kernel
def coord(x, n):
    """Cell index and fraction of x in [0, 1] on a uniform grid of n points (clamped at the ends)."""
    t = min(max(x, 0.0), 1.0) * (n - 1)
    i = min(int(t), n - 2)
    return i, t - i


_TAB = packed_tables()     # compiled in as a constant (the kernels' cache key covers the .npz files)


@kernel
def _dims(t):
    """(offset, n0, n1, n2) of table t in the packed array."""
    h = 4 * t
    return int(_TAB[h]), int(_TAB[h + 1]), int(_TAB[h + 2]), int(_TAB[h + 3])


@kernel
def lerp1(t, x):
    """Table t (X,) at x in [0, 1], linear."""
    off, n0, _, _ = _dims(t)
    i, f = coord(x, n0)
    return _TAB[off + i] * (1 - f) + _TAB[off + i + 1] * f


@kernel
def lerp2(t, x, y):
    """Table t (X, Y) at (x, y) in [0, 1]², bilinear."""
    off, n0, n1, _ = _dims(t)
    i, fx = coord(x, n0)
    j, fy = coord(y, n1)
    r0 = off + i * n1 + j
    r1 = r0 + n1
    return ((_TAB[r0] * (1 - fy) + _TAB[r0 + 1] * fy) * (1 - fx)
            + (_TAB[r1] * (1 - fy) + _TAB[r1 + 1] * fy) * fx)


@kernel
def lerp3(t, x, y, z):
    """Table t (X, Y, Z) at (x, y, z) in [0, 1]³, trilinear: layers k and k + 1 bilinear in (x, y), then in z."""
    off, n0, n1, n2 = _dims(t)
    k, fz = coord(z, n2)
    i, fx = coord(x, n0)
    j, fy = coord(y, n1)
    a = off + (i * n1 + j) * n2 + k         # (i, j, k); (i, j + 1) is + n2, (i + 1, j) is + n1 n2
    b = a + n1 * n2
    lo = ((_TAB[a] * (1 - fy) + _TAB[a + n2] * fy) * (1 - fx)
          + (_TAB[b] * (1 - fy) + _TAB[b + n2] * fy) * fx)
    a, b = a + 1, b + 1
    hi = ((_TAB[a] * (1 - fy) + _TAB[a + n2] * fy) * (1 - fx)
          + (_TAB[b] * (1 - fy) + _TAB[b + n2] * fy) * fx)
    return lo * (1 - fz) + hi * fz


@kernel
def ggx_albedo(mu, rough):
    """E(mu, r) in (0, 1]: single-scattering GGX albedo with F = 1."""
    return lerp2(GGX_E, mu, rough)


@kernel
def _f0_coord(f0):
    """sqrt(F0), the tables' uniform F0 axis."""
    return math.sqrt(min(max(f0, 0.0), 1.0))


@kernel
def dielectric_albedo(mu, rough, f0):
    """E_F(mu, r, F0): GGX reflection albedo with the dielectric Fresnel of normal-incidence reflectance F0."""
    return lerp3(GGX_E_F, mu, rough, _f0_coord(f0) / SQRT_F0_MAX)


@kernel
def glass_albedo(mu, rough, etap):
    """E_glass: R + T of single-scattering rough glass seen from the side of relative index etap (< 1: leaving)."""
    inside = etap < 1.0
    e = 1.0 / etap if inside else etap
    z = ((e - 1.0) / (e + 1.0)) / GLASS_SQRT_F0_MAX
    return lerp3(GLASS_E_IN if inside else GLASS_E_OUT, mu, rough, z)


@kernel
def fresnel_avg(f0):
    """F_avg(F0) = 2 ∫ F(mu) mu dmu of the dielectric of normal-incidence reflectance F0."""
    return lerp1(GGX_F_AVG, _f0_coord(f0) / SQRT_F0_MAX)


@kernel
def multiscatter_scale(mu, rough, F_avg):
    """s (3-tuple) = 1 + F_ms (1 - E(mu)) / E(mu), F_ms = F_avg E_avg / (1 - F_avg (1 - E_avg)) per channel of the
    lobe's mean Fresnel F_avg (3-tuple): single- to multiple-scattering GGX (albedo.multiscatter_scale)."""
    E = max(ggx_albedo(mu, rough), 1e-3)
    E_avg = lerp1(GGX_E_AVG, rough)
    out0 = _ms_channel(F_avg[0], E, E_avg)
    out1 = _ms_channel(F_avg[1], E, E_avg)
    out2 = _ms_channel(F_avg[2], E, E_avg)
    return (out0, out1, out2)


@kernel
def _ms_channel(F_avg, E, E_avg):
    F = min(max(F_avg, 0.0), 1.0)
    F_ms = F * E_avg / max(1.0 - F * (1.0 - E_avg), 1e-6)
    return 1.0 + F_ms * (1.0 - E) / E


@kernel
def sheen_lookup(mu, roughness):
    """(a, b, A): the sheen LTC's parameters and albedo at mu = cos θo (sheen.lookup). Degenerate entries
    (|a| < 1e-5 or A < 1e-5) give (1, 0, 0): a harmless cosine lobe that carries nothing."""
    mu = min(max(mu, 0.0), 1.0)
    r = 0.5 if math.isnan(roughness) else roughness
    r = min(max(r, SHEEN_R_MIN), 1.0)
    a = lerp2(SHEEN_TA, mu, r)
    b = lerp2(SHEEN_TB, mu, r)
    A = lerp2(SHEEN_TALBEDO, mu, r)
    if abs(a) < 1e-5 or A < 1e-5:
        return 1.0, 0.0, 0.0
    return a, b, max(A, 0.0)
