"""Point and spot lights per row (lights/point.py): a delta point, a sphere, or Blender's "Soft Falloff" disk.

Row k of the packed light matrix L (lights_layout.py) holds the light: centre c, radius r, radiance or intensity Le,
the spot's cone. From a shading point p at distance d of c, with n = (p - c) / d:

- radius 0: a delta light, wi = -n, Li = I / d^2, pdf 1 (is_delta).
- a sphere (Soft Falloff off), p outside: wi uniform in the subtended cone, sin^2 theta_max = r^2 / d^2,
  pdf = 1 / (2 pi (1 - cos theta_max)) per sr; p inside: the uniform sphere, pdf = 1 / (4 pi) per sr.
- a disk of radius r facing p (Soft Falloff on): y uniform by area, pdf = t^2 / (pi r^2 cos theta_l) per sr.

The spot mask atten = smoothstep((c_axis - cos_half) spot_smooth), c_axis the cosine to the axis of the
direction from the light taken through the inverse object matrix, is applied along -wi (not inside a sphere).
The few warps the lights share (cone, sphere, concentric disk, orthonormal basis) live here too.
"""
import math

import numpy as np

from . import vec3
from .jit import kernel
from .warps import concentric_disk
from .lights_layout import (KIND, LE, POSITION, RADIUS, SOFT_FALLOFF, SPOT_COS_HALF, SPOT_SMOOTH, col3,
                            local_from_world)

POINT, SPOT, SUN, AREA = 0, 1, 2, 3           # light_set kind codes
INV_4PI = 0.25 / np.pi
ZERO3 = (0.0, 0.0, 0.0)


# --- warps (sampling/warps.py, per row) --------------------------------------------------------------------------

@kernel
def orthonormal_basis(n):
    """Two tangents (s, t) completing unit n to a right-handed frame (Duff et al. 2017, branchless)."""
    sign = 1.0 if n[2] >= 0.0 else -1.0
    a = -1.0 / (sign + n[2])
    b = n[0] * n[1] * a
    s = (1.0 + sign * n[0] * n[0] * a, sign * b, -sign * n[0])
    t = (b, sign + n[1] * n[1] * a, -n[1])
    return s, t


@kernel
def to_world(local, n):
    """local (z along unit n) rotated into n's frame."""
    s, t = orthonormal_basis(n)
    return (local[0] * s[0] + local[1] * t[0] + local[2] * n[0],
            local[0] * s[1] + local[1] * t[1] + local[2] * n[1],
            local[0] * s[2] + local[1] * t[2] + local[2] * n[2])


@kernel
def uniform_cone(axis, one_minus_cos_max, u0, u1):
    """A direction uniform in the cone of 1 - cos theta_max about unit axis (pdf 1 / (2 pi (1 - cos theta_max))
    per sr): (w, cos_theta)."""
    one_minus_cos = u0 * one_minus_cos_max
    cos_t = 1.0 - one_minus_cos
    sin_t = math.sqrt(max(one_minus_cos * (2.0 - one_minus_cos), 0.0))
    phi = 2.0 * np.pi * u1
    return to_world((sin_t * math.cos(phi), sin_t * math.sin(phi), cos_t), axis), cos_t


@kernel
def uniform_sphere(u0, u1):
    """A direction uniform on the sphere, pdf 1 / (4 pi) per sr."""
    z = 1.0 - 2.0 * u0
    r = math.sqrt(max(1.0 - z * z, 0.0))
    phi = 2.0 * np.pi * u1
    return (r * math.cos(phi), r * math.sin(phi), z)


@kernel
def one_minus_cos_from_sin2(sin2):
    """1 - sqrt(1 - sin^2) without cancellation for small angles."""
    return sin2 / (1.0 + math.sqrt(max(1.0 - sin2, 0.0)))


@kernel
def smoothstep(x):
    x = min(max(x, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


# --- point and spot ----------------------------------------------------------------------------------------------

@kernel
def spot_attenuation(L, k, w):
    """Cone mask of light k for the unit direction w from the light; 1 for a point light."""
    if L[k, KIND] != SPOT:
        return 1.0
    local = local_from_world(L, k, w)
    norm = vec3.length(local)
    cos_axis = -local[2] / (norm if norm > 0.0 else 1.0)
    x = cos_axis - L[k, SPOT_COS_HALF]
    smooth = L[k, SPOT_SMOOTH]
    if not np.isfinite(smooth):
        return 1.0 if x > 0.0 else 0.0
    return smoothstep(x * smooth)


@kernel
def _geometry(L, k, p):
    """Centre c, radius r, p - c, its length d and unit direction n (zero when d = 0)."""
    c = col3(L, k, POSITION)
    to_p = vec3.sub(p, c)
    d = vec3.length(to_p)
    safe = d if d > 0.0 else 1.0
    return c, L[k, RADIUS], to_p, d, (to_p[0] / safe, to_p[1] / safe, to_p[2] / safe)


@kernel
def sample(L, k, p, u0, u1):
    """(wi, dist, Li, pdf per sr, is_delta) toward point/spot light k from p (point.sample, one row)."""
    c, r, to_p, d, n = _geometry(L, k, p)
    Le = col3(L, k, LE)
    wi, dist, Li, pdf = ZERO3, 0.0, ZERO3, 0.0
    delta = r <= 0.0
    soft = L[k, SOFT_FALLOFF] != 0.0
    if delta:
        if d > 0.0:
            wi, dist, Li, pdf = vec3.neg(n), d, (Le[0] / (d * d), Le[1] / (d * d), Le[2] / (d * d)), 1.0
    elif not soft and d > r:                         # the sphere's subtended cone
        omc = one_minus_cos_from_sin2((r / d) * (r / d))
        wi, cos_t = uniform_cone(vec3.neg(n), omc, u0, u1)
        h2 = r * r - d * d * max(1.0 - cos_t * cos_t, 0.0)     # law of cosines: the near intersection
        dist, pdf, Li = d * cos_t - math.sqrt(max(h2, 0.0)), 1.0 / (2.0 * np.pi * omc), Le
    elif not soft:                                   # inside the sphere: the uniform sphere, no spot mask
        wi = uniform_sphere(u0, u1)
        b = vec3.dot(wi, to_p)
        dist = -b + math.sqrt(max(b * b - (d * d - r * r), 0.0))
        return wi, dist, Le, INV_4PI, False
    elif d > 0.0:                                    # the soft-falloff disk facing p, uniform by area
        s, t = orthonormal_basis(n)
        x, y = concentric_disk(u0, u1)
        x, y = x * r, y * r
        to_y = vec3.sub(vec3.add(vec3.add(c, vec3.scale(s, x)), vec3.scale(t, y)), p)
        dist = vec3.length(to_y)
        wi = (to_y[0] / dist, to_y[1] / dist, to_y[2] / dist)
        cos_l = -vec3.dot(wi, n)
        pdf = dist * dist / (np.pi * (r * r) * max(cos_l, 1e-300)) if cos_l > 0.0 else 0.0
        Li = Le
    return wi, dist, vec3.scale(Li, spot_attenuation(L, k, vec3.neg(wi))), pdf, delta


@kernel
def disk_hit(c, n, r, o, w):
    """Ray parameter where o + t w crosses the disk (centre c, normal n facing o, radius r); inf on a miss."""
    denom = -vec3.dot(w, n)
    if not denom > 0.0:
        return np.inf
    t = vec3.dot(vec3.sub(o, c), n) / denom
    hit = vec3.sub(vec3.add(o, vec3.scale(w, t if np.isfinite(t) else 0.0)), c)
    return t if vec3.dot(hit, hit) <= r * r else np.inf


@kernel
def pdf(L, k, p, wi):
    """Solid-angle pdf (per sr) that ``sample`` draws wi from p; 0 for delta lights and directions that miss."""
    c, r, to_p, d, n = _geometry(L, k, p)
    if not r > 0.0:
        return 0.0
    if L[k, SOFT_FALLOFF] == 0.0:
        if d <= r:
            return INV_4PI
        sin2_max = (r / (d if d > 0.0 else 1.0)) * (r / (d if d > 0.0 else 1.0))
        cr = vec3.cross(wi, n)                       # sin^2 to the centre, no cancellation
        if vec3.dot(wi, n) < 0.0 and vec3.dot(cr, cr) <= sin2_max * (1.0 + 1e-12):
            return 1.0 / (2.0 * np.pi * one_minus_cos_from_sin2(sin2_max))
        return 0.0
    if not d > 0.0:
        return 0.0
    t = disk_hit(c, n, r, p, wi)
    if not np.isfinite(t):
        return 0.0
    denom = np.pi * r * r * -vec3.dot(wi, n)
    return t * t / (denom if denom > 0.0 else 1.0)


@kernel
def intersect_t(L, k, o, d):
    """Ray parameter of the first hit of (o, d unit) with light k's sphere or disk (radius > 0); inf on a miss.
    The disk faces the ray origin; a spot is one-sided toward its centre."""
    c = col3(L, k, POSITION)
    r = L[k, RADIUS]
    oc = vec3.sub(o, c)
    b = vec3.dot(oc, d)
    if r <= 0.0 or (L[k, KIND] == SPOT and b >= 0.0):
        return np.inf
    if L[k, SOFT_FALLOFF] != 0.0:                    # plane crossing at t = |o - c|^2 / -(d . (o - c))
        if not b < 0.0:
            return np.inf
        t = vec3.dot(oc, oc) / -b
        rel = vec3.add(oc, vec3.scale(d, t))
        return t if vec3.dot(rel, rel) <= r * r else np.inf
    perp = vec3.sub(oc, vec3.scale(d, b))            # closest approach, then +- the half chord
    h2 = r * r - vec3.dot(perp, perp)
    if not h2 >= 0.0:
        return np.inf
    h = math.sqrt(max(h2, 0.0))
    t0, t1 = -b - h, -b + h
    return t0 if t0 > 0.0 else (t1 if t1 > 0.0 else np.inf)


@kernel
def emitted(L, k, o, d):
    """Radiance a ray (o, d) that hit light k sees: L times the spot mask along -d (not inside a sphere)."""
    c, r, to_p, dist, n = _geometry(L, k, o)
    Le = col3(L, k, LE)
    if L[k, SOFT_FALLOFF] == 0.0 and dist <= r:
        return Le
    return vec3.scale(Le, spot_attenuation(L, k, vec3.neg(d)))
