"""Point and spot lights for next-event estimation: a delta point, a sphere, or Blender's "Soft Falloff" disk.

Cycles (``kernel/light/point.h``, ``spot.h``) knows three point geometries, and a spot is one of them masked by a
cone (its power is not spread over the cone):

- radius 0: a delta light of intensity I; E = I atten cos / d^2. BSDF rays never hit it.
- radius r, Soft Falloff off: a sphere of radiance L = P / (4 pi^2 r^2) (same far field as I = P / 4pi). Outside it,
  directions are drawn uniformly in the cone the sphere subtends, sin^2 theta_max = r^2 / d^2, pdf 1 / (2 pi (1 -
  cos theta_max)). Inside it Cycles draws a cosine hemisphere about the shading normal; this module has no normal
  and draws the uniform sphere (pdf 1 / 4pi) instead: same integral, more variance.
- radius r, Soft Falloff on (Blender's default): a disk of radius r and the same radiance L, centred on the light and
  facing the shading point, sampled uniformly by area (pdf t^2 / (pi r^2 cos)). It gives E = L pi r^2 cos / (d^2 + r^2)
  = I cos / (d^2 + r^2): the "soft falloff" near the light.

Spot mask (``spot.h`` spot_light_attenuation): w = the direction from the light to the shading point taken into the
light's local frame through the inverse object matrix (a scaled spot has an elliptic cone), normalised, c = -w.z;
atten = smoothstep((c - cos(spot_size / 2)) / ((1 - cos(spot_size / 2)) spot_blend)), smoothstep(x) = 3x^2 - 2x^3
clamped to [0, 1]. It is evaluated along each sampled ray (-wi), and not inside a spot's sphere (as Cycles).
"""
import numpy as np

from ..sampling import warps
from ..vec import dot
from .light_set import SPOT, LightSample

INV_4PI = 0.25 / np.pi


def one_minus_cos_from_sin2(sin2):
    """1 - sqrt(1 - sin^2) without cancellation for small angles; sin2 in [0, 1]."""
    return sin2 / (1.0 + np.sqrt(np.maximum(1.0 - sin2, 0.0)))


def smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def spot_attenuation(lights, idx, w):
    """(n,) cone mask of lights ``idx`` for unit directions ``w`` (n, 3) from the light; 1 for point lights."""
    local = np.einsum("nij,nj->ni", lights.local_from_world[idx], w)
    norm = np.sqrt(dot(local, local))
    cos_axis = -local[:, 2] / np.where(norm > 0.0, norm, 1.0)
    x = cos_axis - lights.spot_cos_half[idx]
    smooth = lights.spot_smooth[idx]
    hard = ~np.isfinite(smooth)
    ramp = np.where(hard, np.where(x > 0.0, 1.0, 0.0), smoothstep(x * np.where(hard, 0.0, smooth)))
    return np.where(lights.kind[idx] == SPOT, ramp, 1.0)


def _uniform_cone(axis, one_minus_cos_max, u):
    """Directions uniform in the cone about unit ``axis`` (n, 3); returns (w (n, 3), cos_theta (n,))."""
    one_minus_cos = u[:, 0] * one_minus_cos_max
    cos_t = 1.0 - one_minus_cos
    sin_t = np.sqrt(np.maximum(one_minus_cos * (2.0 - one_minus_cos), 0.0))
    phi = 2.0 * np.pi * u[:, 1]
    local = np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], axis=-1)
    return warps.to_world(local, axis), cos_t


def _uniform_sphere(u):
    z = 1.0 - 2.0 * u[:, 0]
    r = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    phi = 2.0 * np.pi * u[:, 1]
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)


def _geometry(lights, idx, p):
    """Per row: centre, radius, vector light -> p, its length d and unit direction (zero when d = 0)."""
    c = lights.position[idx]
    to_p = p - c
    d = np.sqrt(dot(to_p, to_p))
    n = to_p / np.where(d > 0.0, d, 1.0)[:, None]
    return c, lights.radius[idx], to_p, d, n


def sample(lights, idx, p, u):
    """LightSample toward point/spot lights ``idx`` (n,) from points p (n, 3); u (n, 2) uniform."""
    p, u = np.asarray(p, np.float64), np.asarray(u, np.float64)
    c, r, to_p, d, n = _geometry(lights, idx, p)
    Le = lights.Le[idx]
    out = LightSample.zeros(len(idx))
    delta = r <= 0.0
    sphere = ~delta & ~lights.soft_falloff[idx]
    disk = ~delta & lights.soft_falloff[idx]
    out.is_delta = delta.copy()

    # Delta point: wi toward the centre, E = I / d^2.
    ok = delta & (d > 0.0)
    out.wi[ok] = -n[ok]
    out.dist[ok] = d[ok]
    out.Li[ok] = Le[ok] / (d[ok] ** 2)[:, None]
    out.pdf[ok] = 1.0

    # Sphere, shading point outside: the subtended cone; inside: the uniform sphere.
    outside = sphere & (d > r)
    if outside.any():
        i = np.flatnonzero(outside)
        omc = one_minus_cos_from_sin2((r[i] / d[i]) ** 2)
        wi, cos_t = _uniform_cone(-n[i], omc, u[i])
        # Law of cosines for the near intersection; r^2 - d^2 sin^2 >= 0 inside the cone.
        h2 = r[i] ** 2 - d[i] ** 2 * np.maximum(1.0 - cos_t * cos_t, 0.0)
        out.wi[i], out.dist[i] = wi, d[i] * cos_t - np.sqrt(np.maximum(h2, 0.0))
        out.pdf[i] = 1.0 / (2.0 * np.pi * omc)
        out.Li[i] = Le[i]
    inside = sphere & (d <= r)
    if inside.any():
        i = np.flatnonzero(inside)
        wi = _uniform_sphere(u[i])
        b = dot(wi, to_p[i])
        out.wi[i] = wi
        out.dist[i] = -b + np.sqrt(np.maximum(b * b - (d[i] ** 2 - r[i] ** 2), 0.0))
        out.pdf[i] = INV_4PI
        out.Li[i] = Le[i]

    # Soft-falloff disk facing the shading point, sampled uniformly by area.
    ok = disk & (d > 0.0)
    if ok.any():
        i = np.flatnonzero(ok)
        s, t = warps.orthonormal_basis(n[i])
        xy = warps.sample_concentric_disk(u[i]) * r[i][:, None]
        y = c[i] + xy[:, 0:1] * s + xy[:, 1:2] * t
        to_y = y - p[i]
        dist = np.sqrt(dot(to_y, to_y))
        wi = to_y / dist[:, None]
        cos_l = -dot(wi, n[i])
        out.wi[i], out.dist[i] = wi, dist
        out.pdf[i] = np.where(cos_l > 0.0, dist * dist / (np.pi * r[i] ** 2 * np.maximum(cos_l, 1e-300)), 0.0)
        out.Li[i] = Le[i]

    # Cone mask, along -wi (outside the sphere only).
    mask = ~(sphere & (d <= r))
    out.Li *= np.where(mask, spot_attenuation(lights, idx, -out.wi), 1.0)[:, None]
    return out


def pdf(lights, idx, p, wi):
    """(n,) solid-angle pdf that ``sample`` draws wi (n, 3) from p; 0 for delta lights and directions that miss."""
    p, wi = np.asarray(p, np.float64), np.asarray(wi, np.float64)
    c, r, to_p, d, n = _geometry(lights, idx, p)
    out = np.zeros(len(idx))
    sphere = (r > 0.0) & ~lights.soft_falloff[idx]
    disk = (r > 0.0) & lights.soft_falloff[idx] & (d > 0.0)
    outside = sphere & (d > r)
    sin2_max = np.where(outside, (r / np.where(d > 0.0, d, 1.0)) ** 2, 0.0)
    # In the cone: sin^2 of the angle to the centre (a cross product, no cancellation) below sin^2 theta_max.
    cross = np.cross(wi, n)
    in_cone = (dot(wi, n) < 0.0) & (dot(cross, cross) <= sin2_max * (1.0 + 1e-12))
    omc = one_minus_cos_from_sin2(sin2_max)
    out = np.where(outside & in_cone, 1.0 / (2.0 * np.pi * np.where(outside, omc, 1.0)), out)
    out = np.where(sphere & (d <= r), INV_4PI, out)
    t = disk_hit(c, n, r, p, wi)
    cos_l = -dot(wi, n)
    ok = disk & np.isfinite(t)
    denom = np.where(ok, np.pi * r * r * cos_l, 1.0)
    return np.where(ok, np.where(ok, t, 0.0) ** 2 / np.where(denom > 0.0, denom, 1.0), out)


def disk_hit(c, n, r, o, w):
    """Ray parameter where o + t w (n, 3) crosses the disk (c, normal n facing o, radius r); inf on a miss."""
    denom = -dot(w, n)
    ok = denom > 0.0
    t = np.where(ok, dot(o - c, n) / np.where(ok, denom, 1.0), np.inf)
    hit = o + w * np.where(np.isfinite(t), t, 0.0)[:, None] - c
    return np.where(ok & (dot(hit, hit) <= r * r), t, np.inf)


def intersect_t(lights, rows, o, d):
    """(N, C) ray parameter of the first hit of each ray (o, d (N, 3) float64) with each light ``rows`` (C,);
    inf on a miss. Spheres and soft-falloff disks only (radius > 0); spots are one-sided toward their centre."""
    c = lights.position[rows][None]                 # (1, C, 3)
    r = lights.radius[rows][None]
    oc = o[:, None, :] - c                          # (N, C, 3)
    b = np.einsum("nck,nk->nc", oc, d)              # d . (o - c)
    dist2 = np.einsum("nck,nck->nc", oc, oc)
    # Sphere: closest approach along the ray, then +- the half chord (stable for tiny spheres far away).
    perp = oc - b[..., None] * d[:, None, :]
    h2 = r * r - np.einsum("nck,nck->nc", perp, perp)
    h = np.sqrt(np.maximum(h2, 0.0))
    t0, t1 = -b - h, -b + h
    t_sphere = np.where(h2 >= 0.0, np.where(t0 > 0.0, t0, np.where(t1 > 0.0, t1, np.inf)), np.inf)
    # Disk facing the ray origin, normal (o - c) / |o - c|: plane crossing at t = |o - c|^2 / -(d . (o - c)).
    ok = b < 0.0
    t_disk = np.where(ok, dist2 / np.where(ok, -b, 1.0), np.inf)
    rel = oc + np.where(ok, t_disk, 0.0)[..., None] * d[:, None, :]
    t_disk = np.where(ok & (np.einsum("nck,nck->nc", rel, rel) <= r * r), t_disk, np.inf)
    soft = lights.soft_falloff[rows][None]
    t = np.where(soft, t_disk, t_sphere)
    one_sided = (lights.kind[rows] == SPOT)[None] & (b >= 0.0)
    return np.where(one_sided | (r <= 0.0), np.inf, t)


def emitted(lights, idx, o, d):
    """(n, 3) radiance a ray (o, d) that hit light ``idx`` sees: L x the spot mask along -d (not inside a sphere)."""
    c, r, to_p, dist, n = _geometry(lights, idx, o)
    inside = ~lights.soft_falloff[idx] & (dist <= r)
    return lights.Le[idx] * np.where(inside, 1.0, spot_attenuation(lights, idx, -d))[:, None]
