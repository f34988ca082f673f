"""Area lights (square, rectangle, disk, ellipse) for next-event estimation: one-sided, emitting along local -z.

Cycles (``kernel/light/area.h``, ``scene/light.cpp``): radiance L = P / (pi A) with A = size_u size_v for square and
rectangle and A = pi/4 size_u size_v for disk and ellipse (sizes include the object's scale). A point p sees the
light only from the emitting side, dot(p - c, n) > 0 with n = local -z.

- Rectangles are sampled by solid angle: the spherical rectangle of Urena, Fajardo and King (EGSR 2013), pdf 1 / S
  with S the solid angle. Where S is too small for the map to be accurate (S < 1e-12 sr, or seen edge-on) they fall
  back to uniform area sampling, pdf t^2 / (A cos theta_l); the choice depends only on p, so sample and pdf agree.
- Disks and ellipses are sampled uniformly by area (Shirley-Chiu map), as Cycles does.
- Spread s < pi (Cycles' soft-box grid, area_light_spread_attenuation): L is scaled by
  max((tan(s/2) - tan theta_l) / (tan(s/2) - s/2), 0), theta_l the angle between n and the emitted ray; the
  normalisation keeps the power at pi L A. Sampling still covers the whole light (Cycles samples only the lit part:
  less variance, same mean). Spread 0 is a collimated beam: a delta light along -n of irradiance pi L = P / A under
  the light's footprint, which BSDF rays never hit (Cycles disables MIS for it).
"""
import numpy as np

from ..sampling import warps
from ..vec import dot
from .light_set import LightSample

SOLID_ANGLE_MIN = 1e-12      # sr; below it rectangles fall back to area sampling (float64 keeps ~1e-4 there)
EDGE_ON = 1.0 - 1e-14        # every corner within ~1e-7 rad of the light's plane: area sampling


def _frame(lights, idx):
    """Centre, unit u, v axes, emission normal n, sizes and area per row."""
    f = np.take(lights.frame, idx, axis=0)
    len_u, len_v = lights.size_u[idx], lights.size_v[idx]
    return np.take(lights.position, idx, axis=0), f[:, :, 0], f[:, :, 1], -f[:, :, 2], len_u, len_v, \
        lights.area[idx]


def tan_minus_angle(h):
    """tan h - h, by its Taylor series where it would cancel (h < 0.05)."""
    h2 = h * h
    series = h * h2 * (1.0 / 3.0 + h2 * (2.0 / 15.0 + h2 * 17.0 / 315.0))
    return np.where(h < 0.05, series, np.tan(np.minimum(h, np.pi / 2 - 1e-12)) - h)


def spread_attenuation(spread, cos_l):
    """(n,) Cycles' spread factor for emission at cos theta_l from the normal; 1 for spread >= pi."""
    h = 0.5 * spread
    lambert = spread >= np.pi
    tan_h = np.tan(np.where(lambert | (h <= 0.0), 0.25, h))
    cos_l = np.clip(cos_l, 0.0, 1.0)
    tan_l = np.sqrt(np.maximum(1.0 - cos_l * cos_l, 0.0)) / np.maximum(cos_l, 1e-300)
    norm = 1.0 / np.where(lambert | (h <= 0.0), 1.0, tan_minus_angle(np.maximum(h, 1e-30)))
    return np.where(lambert, 1.0, np.where(h > 0.0, np.maximum((tan_h - tan_l) * norm, 0.0), 0.0))


def _inside(local_u, local_v, len_u, len_v, ellipse):
    ru, rv = 2.0 * local_u / np.where(len_u > 0, len_u, 1.0), 2.0 * local_v / np.where(len_v > 0, len_v, 1.0)
    return np.where(ellipse, ru * ru + rv * rv <= 1.0, (np.abs(ru) <= 1.0) & (np.abs(rv) <= 1.0))


def spherical_rectangle(p, c, u_axis, v_axis, len_u, len_v):
    """Constants of the rectangle as seen from p (n, 3): a dict with the local frame and S (n,) in sr."""
    z = np.cross(u_axis, v_axis)
    to_c = c - p
    z0 = dot(to_c, z)
    flip = z0 > 0.0                                    # make z point away from the rectangle: z0 <= 0
    z = np.where(flip[:, None], -z, z)
    z0 = -np.abs(z0)
    xc, yc = dot(to_c, u_axis), dot(to_c, v_axis)
    x0, x1 = xc - 0.5 * len_u, xc + 0.5 * len_u
    y0, y1 = yc - 0.5 * len_v, yc + 0.5 * len_v
    # z components of the four edge-plane normals; asin of the corner terms avoids acos' cancellation near pi/2.
    nz = np.stack([-y0, x1, y1, -x0], axis=-1)
    norm = np.sqrt(nz * nz + (z0 * z0)[:, None])
    nz = np.where(norm > 0.0, nz / np.where(norm > 0.0, norm, 1.0), 1.0)
    g = np.arcsin(np.clip(-nz * np.roll(nz, -1, axis=1), -1.0, 1.0))   # g_i = pi/2 - internal angle i
    S = -g.sum(axis=1)
    return dict(z=z, z0=z0, x0=x0, x1=x1, y0=y0, y1=y1, nz=nz, g=g, S=S)


def _use_solid_angle(sr, ellipse):
    return ~ellipse & (sr["S"] >= SOLID_ANGLE_MIN) & (np.min(sr["nz"] ** 2, axis=1) <= EDGE_ON)


def _sample_spherical_rectangle(sr, p, u_axis, v_axis, u):
    """Points (n, 3) on the rectangle, uniform in the solid angle it subtends from p."""
    b0, b1 = sr["nz"][:, 0], sr["nz"][:, 2]
    z0, x0, x1, y0, y1 = sr["z0"], sr["x0"], sr["x1"], sr["y0"], sr["y1"]
    with np.errstate(divide="ignore", invalid="ignore"):
        au = u[:, 0] * sr["S"] + sr["g"][:, 2] + sr["g"][:, 3]
        fu = (np.cos(au) * b0 + b1) / np.sin(au)
        cu = np.nan_to_num(np.copysign(1.0, fu) / np.sqrt(fu * fu + b0 * b0))
        cu = np.clip(cu, -1.0, 1.0)
        xu = np.clip(-(cu * z0) / np.maximum(np.sqrt(1.0 - cu * cu), 1e-300), x0, x1)
        d2 = xu * xu + z0 * z0
        h0 = y0 / np.sqrt(d2 + y0 * y0)
        h1 = y1 / np.sqrt(d2 + y1 * y1)
        hv = h0 + u[:, 1] * (h1 - h0)
        hv2 = hv * hv
        yv = np.where(hv2 < 1.0 - 1e-15, hv * np.sqrt(d2 / np.maximum(1.0 - hv2, 1e-300)), y1)
    yv = np.clip(yv, y0, y1)
    return p + xu[:, None] * u_axis + yv[:, None] * v_axis + z0[:, None] * sr["z"]


def sample(lights, idx, p, u):
    """LightSample toward area lights ``idx`` (n,) from p (n, 3); u (n, 2) uniform."""
    p, u = np.asarray(p, np.float64), np.asarray(u, np.float64)
    c, ax_u, ax_v, n, len_u, len_v, area = _frame(lights, idx)
    ellipse = lights.is_area_ellipse[idx]
    spread = lights.spread[idx]
    out = LightSample.zeros(len(idx))
    height = dot(p - c, n)                              # > 0 on the emitting side
    live = (height > 0.0) & (area > 0.0)

    # Spread 0: a beam along -n, lighting the light's footprint with irradiance pi L.
    out.is_delta = spread <= 0.0
    if out.is_delta.any():
        beam = live & out.is_delta
        rel = p - c
        foot = _inside(dot(rel, ax_u), dot(rel, ax_v), len_u, len_v, ellipse)
        out.wi[beam] = -n[beam]
        out.dist[beam] = height[beam]
        out.pdf[beam] = np.where(foot[beam], 1.0, 0.0)
        out.Li[beam] = np.pi * lights.Le[idx][beam] * foot[beam][:, None]
    live &= spread > 0.0
    sr = spherical_rectangle(p, c, ax_u, ax_v, len_u, len_v)
    by_angle = live & _use_solid_angle(sr, ellipse)
    by_area = live & ~by_angle
    y = np.zeros_like(p)
    if by_angle.all():                                  # the usual case: no gathers
        y = _sample_spherical_rectangle(sr, p, ax_u, ax_v, u)
    elif by_angle.any():
        i = np.flatnonzero(by_angle)
        y[i] = _sample_spherical_rectangle({k: v[i] for k, v in sr.items()}, p[i], ax_u[i], ax_v[i], u[i])
    if by_area.any():
        i = np.flatnonzero(by_area)
        disk = warps.sample_concentric_disk(u[i])
        square = 2.0 * u[i] - 1.0
        xy = np.where(ellipse[i][:, None], disk, square) * 0.5 * np.stack([len_u[i], len_v[i]], axis=-1)
        y[i] = c[i] + xy[:, 0:1] * ax_u[i] + xy[:, 1:2] * ax_v[i]
    i = np.flatnonzero(live)
    to_y = y[i] - p[i]
    dist = np.sqrt(dot(to_y, to_y))
    wi = to_y / np.where(dist > 0.0, dist, 1.0)[:, None]
    cos_l = -dot(wi, n[i])
    out.wi[i], out.dist[i] = wi, dist
    area_pdf = dist * dist / (area[i] * np.maximum(cos_l, 1e-300))
    out.pdf[i] = np.where(cos_l > 0.0, np.where(by_angle[i], 1.0 / np.where(by_angle[i], sr["S"][i], 1.0),
                                                 area_pdf), 0.0)
    out.Li[i] = lights.Le[idx][i] * spread_attenuation(spread[i], cos_l)[:, None]
    return out


def plane_hit(c, ax_u, ax_v, n, len_u, len_v, ellipse, o, w):
    """(n,) ray parameter where o + t w meets the light's front face (one-sided), inf on a miss."""
    denom = dot(w, n)
    front = (denom < 0.0) & (dot(o - c, n) > 0.0)
    t = np.where(front, dot(c - o, n) / np.where(front, denom, -1.0), np.inf)
    rel = o + w * np.where(np.isfinite(t), t, 0.0)[:, None] - c
    return np.where(front & _inside(dot(rel, ax_u), dot(rel, ax_v), len_u, len_v, ellipse), t, np.inf)


def pdf(lights, idx, p, wi):
    """(n,) solid-angle pdf that ``sample`` draws wi (n, 3) from p; 0 for spread 0 and for directions that miss."""
    p, wi = np.asarray(p, np.float64), np.asarray(wi, np.float64)
    c, ax_u, ax_v, n, len_u, len_v, area = _frame(lights, idx)
    ellipse = lights.is_area_ellipse[idx]
    t = plane_hit(c, ax_u, ax_v, n, len_u, len_v, ellipse, p, wi)
    ok = np.isfinite(t) & (area > 0.0) & (lights.spread[idx] > 0.0)
    sr = spherical_rectangle(p, c, ax_u, ax_v, len_u, len_v)
    cos_l = np.maximum(-dot(wi, n), 1e-300)
    area_pdf = np.where(ok, t, 0.0) ** 2 / (np.where(area > 0.0, area, 1.0) * cos_l)
    by_angle = _use_solid_angle(sr, ellipse)
    return np.where(ok, np.where(by_angle, 1.0 / np.where(by_angle, sr["S"], 1.0), area_pdf), 0.0)


def intersect_t(lights, rows, o, d):
    """(N, C) ray parameter of each ray (o, d (N, 3)) with the front face of each light ``rows`` (C,); inf = miss."""
    N, C = len(o), len(rows)
    rep = np.repeat                                   # pairs flattened to N * C rows, light fastest
    c, ax_u, ax_v, n, len_u, len_v, _ = (np.tile(a, (N, 1)) if a.ndim == 2 else np.tile(a, N)
                                         for a in _frame(lights, rows))
    ellipse = np.tile(lights.is_area_ellipse[rows], N)
    t = plane_hit(c, ax_u, ax_v, n, len_u, len_v, ellipse, rep(o, C, axis=0), rep(d, C, axis=0))
    return t.reshape(N, C)


def emitted(lights, idx, o, d):
    """(n, 3) radiance a ray with direction d (n, 3) that hit area light ``idx`` sees: L x spread factor."""
    n = -lights.frame[idx][:, :, 2]
    return lights.Le[idx] * spread_attenuation(lights.spread[idx], -dot(np.asarray(d, np.float64), n))[:, None]
