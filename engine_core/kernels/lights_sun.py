"""The sun per row (lights/sun.py): a distant light about the light's local +z, of half-angle a = angle / 2.

Angle 0: a delta direction, Li = E (the irradiance on a surface facing it), pdf 1, never seen by escaping rays.
With an angle: radiance L = S / (pi sin^2 a) over the cone, directions uniform in it,
pdf = 1 / (2 pi (1 - cos a)) per sr, and escaping rays within a of the axis see L (MIS-weighted per sun).
"""
import math

import numpy as np

from . import vec3
from .jit import kernel
from .lights_layout import LE, SUN_HALF_ANGLE, col3, frame_axis
from .lights_point import uniform_cone


@kernel
def _axis(L, k):
    """Unit direction toward sun k (the light's local +z)."""
    return frame_axis(L, k, 2)


@kernel
def _one_minus_cos(a):
    s = math.sin(0.5 * a)
    return 2.0 * (s * s)                          # 1 - cos a without cancellation


@kernel
def sample(L, k, u0, u1):
    """(wi, dist = inf, Li, pdf per sr, is_delta) toward sun k."""
    a = L[k, SUN_HALF_ANGLE]
    Le = col3(L, k, LE)
    if a <= 0.0:
        return _axis(L, k), np.inf, Le, 1.0, True
    omc = _one_minus_cos(a)
    wi, _ = uniform_cone(_axis(L, k), omc, u0, u1)
    return wi, np.inf, Le, 1.0 / (2.0 * np.pi * omc), False


@kernel
def in_cone(axis, a, w):
    """w within angle a of axis, compared by the angle (stable for tiny suns)."""
    cr = vec3.cross(w, axis)
    return math.atan2(math.sqrt(vec3.dot(cr, cr)), vec3.dot(w, axis)) <= a


@kernel
def pdf(L, k, wi):
    """Solid-angle pdf (per sr) of drawing wi toward sun k: uniform in the cone, 0 outside it and for angle 0."""
    a = L[k, SUN_HALF_ANGLE]
    if not (a > 0.0 and in_cone(_axis(L, k), a, wi)):
        return 0.0
    omc = _one_minus_cos(a)
    return 1.0 / (2.0 * np.pi * (omc if omc > 0.0 else 1.0))


@kernel
def escaped_radiance(L, k, d):
    """Radiance of sun k (an angle > 0) seen along an escaping direction d: L inside the cone, else 0."""
    if in_cone(_axis(L, k), L[k, SUN_HALF_ANGLE], d):
        return col3(L, k, LE)
    return (0.0, 0.0, 0.0)
