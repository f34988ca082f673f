"""Area lights per row (lights/area.py): square, rectangle, disk, ellipse; one-sided, emitting along local -z.

Light k: centre c, unit axes u, v (the frame's columns 0, 1), emission normal n = -frame[:, 2], extents len_u,
len_v, area A (pi/4 len_u len_v for disk and ellipse), radiance L. A point p sees it only from the emitting side,
(p - c) . n > 0.

- Rectangles are sampled by solid angle (the spherical rectangle of Urena, Fajardo and King, EGSR 2013):
  pdf = 1 / S per sr, S the subtended solid angle; where S < 1e-12 sr or seen edge-on, uniform by area instead,
  pdf = t^2 / (A cos theta_l) per sr (the choice depends only on p: sample and pdf agree).
- Disks and ellipses uniform by area (concentric map), the same area pdf.
- Spread s < pi scales L by max((tan(s/2) - tan theta_l) / (tan(s/2) - s/2), 0); spread 0 is a delta beam along
  -n of irradiance pi L under the light's footprint (pdf 1, is_delta).
"""
import math

import numpy as np

from . import vec3
from .jit import kernel
from .lights_layout import AREA, ELLIPSE, LE, POSITION, SIZE_U, SIZE_V, SPREAD, col3, frame_axis
from .lights_point import ZERO3
from .warps import concentric_disk

SOLID_ANGLE_MIN = 1e-12      # sr; below it rectangles fall back to area sampling
EDGE_ON = 1.0 - 1e-14        # every corner within ~1e-7 rad of the light's plane: area sampling


@kernel
def _frame(L, k):
    """Centre, unit u, v axes, emission normal n (local -z)."""
    return col3(L, k, POSITION), frame_axis(L, k, 0), frame_axis(L, k, 1), vec3.neg(frame_axis(L, k, 2))


@kernel
def tan_minus_angle(h):
    """tan h - h, by its Taylor series where it would cancel (h < 0.05)."""
    if h < 0.05:
        h2 = h * h
        return h * h2 * (1.0 / 3.0 + h2 * (2.0 / 15.0 + h2 * 17.0 / 315.0))
    return math.tan(min(h, np.pi / 2 - 1e-12)) - h


@kernel
def spread_attenuation(spread, cos_l):
    """Cycles' spread factor for emission at cos theta_l from the normal; 1 for spread >= pi, 0 for spread 0."""
    if spread >= np.pi:
        return 1.0
    h = 0.5 * spread
    if not h > 0.0:
        return 0.0
    cos_l = min(max(cos_l, 0.0), 1.0)
    tan_l = math.sqrt(max(1.0 - cos_l * cos_l, 0.0)) / max(cos_l, 1e-300)
    return max((math.tan(h) - tan_l) * (1.0 / tan_minus_angle(max(h, 1e-30))), 0.0)


@kernel
def _inside(local_u, local_v, len_u, len_v, ellipse):
    ru = 2.0 * local_u / (len_u if len_u > 0 else 1.0)
    rv = 2.0 * local_v / (len_v if len_v > 0 else 1.0)
    if ellipse:
        return ru * ru + rv * rv <= 1.0
    return abs(ru) <= 1.0 and abs(rv) <= 1.0


@kernel
def spherical_rectangle(p, c, ax_u, ax_v, len_u, len_v):
    """The rectangle seen from p: (z, z0, x0, x1, y0, y1, nz (4,), g (4,), S sr); z points away from it (z0 <= 0),
    nz the z components of the edge planes' normals, g_i = pi/2 - internal angle i, S = -sum g."""
    z = vec3.cross(ax_u, ax_v)
    to_c = vec3.sub(c, p)
    z0 = vec3.dot(to_c, z)
    if z0 > 0.0:
        z = vec3.neg(z)
    z0 = -abs(z0)
    xc, yc = vec3.dot(to_c, ax_u), vec3.dot(to_c, ax_v)
    x0, x1 = xc - 0.5 * len_u, xc + 0.5 * len_u
    y0, y1 = yc - 0.5 * len_v, yc + 0.5 * len_v
    nz = _unit_z(-y0, z0), _unit_z(x1, z0), _unit_z(y1, z0), _unit_z(-x0, z0)
    g = (_corner(nz[0], nz[1]), _corner(nz[1], nz[2]), _corner(nz[2], nz[3]), _corner(nz[3], nz[0]))
    S = -(((g[0] + g[1]) + g[2]) + g[3])
    return z, z0, x0, x1, y0, y1, nz, g, S


@kernel
def _unit_z(a, z0):
    norm = math.sqrt(a * a + z0 * z0)
    return a / norm if norm > 0.0 else 1.0


@kernel
def _corner(a, b):
    return math.asin(min(max(-a * b, -1.0), 1.0))


@kernel
def _use_solid_angle(S, nz, ellipse):
    m = min(min(nz[0] * nz[0], nz[1] * nz[1]), min(nz[2] * nz[2], nz[3] * nz[3]))
    return (not ellipse) and S >= SOLID_ANGLE_MIN and m <= EDGE_ON


@kernel
def _clip(x, lo, hi):
    """np.clip: min(max(x, lo), hi), NaN kept."""
    if np.isnan(x):
        return x
    return min(max(x, lo), hi)


@kernel
def _nan_to_num(x):
    if np.isnan(x):
        return 0.0
    if np.isinf(x):
        return 1.7976931348623157e308 if x > 0 else -1.7976931348623157e308
    return x


@kernel
def _sample_spherical_rectangle(sr, p, ax_u, ax_v, u0, u1):
    """A point on the rectangle, uniform in the solid angle it subtends from p."""
    z, z0, x0, x1, y0, y1, nz, g, S = sr
    b0, b1 = nz[0], nz[2]
    au = u0 * S + g[2] + g[3]
    fu = (math.cos(au) * b0 + b1) / math.sin(au)    # +-inf or nan at sin = 0 (error_model numpy), as NumPy
    cu = _clip(_nan_to_num(np.copysign(1.0, fu) / math.sqrt(fu * fu + b0 * b0)), -1.0, 1.0)
    xu = _clip(-(cu * z0) / max(math.sqrt(1.0 - cu * cu), 1e-300), x0, x1)
    d2 = xu * xu + z0 * z0
    h0 = y0 / math.sqrt(d2 + y0 * y0)
    h1 = y1 / math.sqrt(d2 + y1 * y1)
    hv = h0 + u1 * (h1 - h0)
    hv2 = hv * hv
    yv = hv * math.sqrt(d2 / max(1.0 - hv2, 1e-300)) if hv2 < 1.0 - 1e-15 else y1
    yv = _clip(yv, y0, y1)
    return vec3.add(vec3.add(vec3.add(p, vec3.scale(ax_u, xu)), vec3.scale(ax_v, yv)), vec3.scale(z, z0))


@kernel
def sample(L, k, p, u0, u1):
    """(wi, dist, Li, pdf per sr, is_delta) toward area light k from p (area.sample, one row)."""
    c, ax_u, ax_v, n = _frame(L, k)
    len_u, len_v, area = L[k, SIZE_U], L[k, SIZE_V], L[k, AREA]
    ellipse, spread = L[k, ELLIPSE] != 0.0, L[k, SPREAD]
    delta = spread <= 0.0
    height = vec3.dot(vec3.sub(p, c), n)
    if not (height > 0.0 and area > 0.0):
        return ZERO3, 0.0, ZERO3, 0.0, delta
    Le = col3(L, k, LE)
    if delta:                                        # the beam along -n under the footprint
        rel = vec3.sub(p, c)
        if _inside(vec3.dot(rel, ax_u), vec3.dot(rel, ax_v), len_u, len_v, ellipse):
            return vec3.neg(n), height, vec3.scale(Le, np.pi), 1.0, True
        return vec3.neg(n), height, ZERO3, 0.0, True
    sr = spherical_rectangle(p, c, ax_u, ax_v, len_u, len_v)
    S = sr[8]
    by_angle = _use_solid_angle(S, sr[6], ellipse)
    if by_angle:
        y = _sample_spherical_rectangle(sr, p, ax_u, ax_v, u0, u1)
    else:
        if ellipse:
            x, yy = concentric_disk(u0, u1)
        else:
            x, yy = 2.0 * u0 - 1.0, 2.0 * u1 - 1.0
        x, yy = x * 0.5 * len_u, yy * 0.5 * len_v
        y = vec3.add(vec3.add(c, vec3.scale(ax_u, x)), vec3.scale(ax_v, yy))
    to_y = vec3.sub(y, p)
    dist = vec3.length(to_y)
    safe = dist if dist > 0.0 else 1.0
    wi = (to_y[0] / safe, to_y[1] / safe, to_y[2] / safe)
    cos_l = -vec3.dot(wi, n)
    pdf = 0.0
    if cos_l > 0.0:
        pdf = 1.0 / S if by_angle else dist * dist / (area * max(cos_l, 1e-300))
    return wi, dist, vec3.scale(Le, spread_attenuation(spread, cos_l)), pdf, False


@kernel
def plane_hit(L, k, o, w):
    """Ray parameter where o + t w meets light k's front face (one-sided), inf on a miss."""
    c, ax_u, ax_v, n = _frame(L, k)
    denom = vec3.dot(w, n)
    if not (denom < 0.0 and vec3.dot(vec3.sub(o, c), n) > 0.0):
        return np.inf
    t = vec3.dot(vec3.sub(c, o), n) / denom
    rel = vec3.sub(vec3.add(o, vec3.scale(w, t if np.isfinite(t) else 0.0)), c)
    if _inside(vec3.dot(rel, ax_u), vec3.dot(rel, ax_v), L[k, SIZE_U], L[k, SIZE_V], L[k, ELLIPSE] != 0.0):
        return t
    return np.inf


@kernel
def pdf(L, k, p, wi):
    """Solid-angle pdf (per sr) that ``sample`` draws wi from p; 0 for spread 0 and for directions that miss."""
    area = L[k, AREA]
    t = plane_hit(L, k, p, wi)
    if not (np.isfinite(t) and area > 0.0 and L[k, SPREAD] > 0.0):
        return 0.0
    c, ax_u, ax_v, n = _frame(L, k)
    sr = spherical_rectangle(p, c, ax_u, ax_v, L[k, SIZE_U], L[k, SIZE_V])
    if _use_solid_angle(sr[8], sr[6], L[k, ELLIPSE] != 0.0):
        return 1.0 / sr[8]
    return t * t / (area * max(-vec3.dot(wi, n), 1e-300))


@kernel
def intersect_t(L, k, o, d):
    """Ray parameter of (o, d) with light k's front face; inf on a miss."""
    return plane_hit(L, k, o, d)


@kernel
def emitted(L, k, o, d):
    """Radiance a ray with direction d that hit area light k sees: L times the spread factor."""
    n = vec3.neg(frame_axis(L, k, 2))
    return vec3.scale(col3(L, k, LE), spread_attenuation(L[k, SPREAD], -vec3.dot(d, n)))
