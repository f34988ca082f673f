"""The sun: a distant light of irradiance S (W/m^2) on a surface facing it, for next-event estimation.

Cycles (``kernel/light/distant.h``, ``scene/light.cpp``): Blender's sun ``angle`` is the angular diameter, so the
sun is a cone of half-angle a = angle / 2 about the light's local +z (light travels along -z). Its radiance is
L = S / (pi sin^2 a) (the "disk area" pi sin^2 a), constant over the cone, so a surface tilted by theta (with the
whole cone above its horizon) receives E = L pi sin^2 a cos theta = S cos theta. Directions are drawn uniformly
in the cone, pdf 1 / (2 pi (1 - cos a)).

Angle 0 is a delta direction (E = S cos theta, pdf 1): Cycles then never lets an escaping ray see it
(distant_light_intersect returns false), and it only reaches surfaces through next-event estimation. With an angle,
escaping rays whose direction lies within a of the axis see L (``escaped_radiance``), which is how Cycles
MIS-weights the two strategies.
"""
import numpy as np

from ..vec import dot
from .light_set import SUN, LightSample
from .point import _uniform_cone


def _one_minus_cos(a):
    return 2.0 * np.sin(0.5 * a) ** 2             # 1 - cos a without cancellation


def sample(lights, idx, p, u):
    """LightSample toward suns ``idx`` (n,) (p is unused: the sun is at infinity); u (n, 2) uniform."""
    n = len(idx)
    axis = lights.frame[idx][:, :, 2]             # toward the sun
    a = lights.sun_half_angle[idx]
    out = LightSample.zeros(n)
    out.dist[:] = np.inf
    out.Li[:] = lights.Le[idx]
    delta = a <= 0.0
    out.is_delta = delta.copy()
    out.wi[delta] = axis[delta]
    out.pdf[delta] = 1.0
    cone = np.flatnonzero(~delta)
    if len(cone):
        omc = _one_minus_cos(a[cone])
        out.wi[cone], _ = _uniform_cone(axis[cone], omc, np.asarray(u, np.float64)[cone])
        out.pdf[cone] = 1.0 / (2.0 * np.pi * omc)
    return out


def pdf(lights, idx, p, wi):
    """(n,) pdf of drawing wi (n, 3) toward suns ``idx``: uniform in the cone, 0 outside it and for angle 0."""
    axis = lights.frame[idx][:, :, 2]
    a = lights.sun_half_angle[idx]
    omc = _one_minus_cos(a)
    inside = in_cone(axis, a, np.asarray(wi, np.float64))
    return np.where((a > 0.0) & inside, 1.0 / (2.0 * np.pi * np.where(omc > 0.0, omc, 1.0)), 0.0)


def in_cone(axis, a, w):
    """(n,) bool: w (n, 3) within angle a (n,) of axis (n, 3); compared by the angle, stable for tiny suns."""
    cross = np.cross(w, axis)
    angle = np.arctan2(np.sqrt(dot(cross, cross)), dot(w, axis))
    return angle <= a


def escaped_radiance(lights, d):
    """Radiance of the suns with an angle seen along escaping directions d (N, 3).

    Returns (sun_idx (S,) int64 rows of the lights, Le (N, S, 3) float64): each sun's L where d is within its
    half-angle, else 0. Kept per sun so the caller can MIS-weight each with pdf_li (Cycles weights every distant
    light separately). Suns with angle 0 are never seen (as in Cycles).
    """
    d = np.asarray(d, np.float64)
    sun_idx = np.flatnonzero((lights.kind == SUN) & (lights.sun_half_angle > 0.0))
    Le = np.zeros((len(d), len(sun_idx), 3))
    for j, k in enumerate(sun_idx):                # S is a handful: one vectorised pass per sun
        axis = np.broadcast_to(lights.frame[k, :, 2], d.shape)
        inside = in_cone(axis, np.full(len(d), lights.sun_half_angle[k]), d)
        Le[inside, j] = lights.Le[k]
    return sun_idx, Le
