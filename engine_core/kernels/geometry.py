"""Hit points, normals and spawned ray origins (geometry.py) per row: the same float64 arithmetic on the float32
vertices, the same error bound and push off the surface."""
import math

import numpy as np

from ..geometry import GAMMA7, _REL_FLOOR, _SAFETY
from . import vec3
from .jit import kernel


@kernel
def surface(vertices, normals, corner_normals, smooth, prim, b1, b2, wo):
    """geometry.surface_interaction for one hit: (p, p_error, ng, ns, front).

    vertices (T', 3, 3) float32 and normals (T', 3) of the accelerator's primitives; corner_normals (T', 3, 3) when
    ``smooth`` (else unused); prim the hit primitive; b1, b2 its barycentrics (float32 values); wo = -d (unit).
    ng and ns are turned to wo's side; a degenerate interpolated normal falls back to ng.
    """
    u, v = np.float64(b1), np.float64(b2)
    w = 1.0 - u - v
    t0 = (w * vertices[prim, 0, 0], w * vertices[prim, 0, 1], w * vertices[prim, 0, 2])
    t1 = (u * vertices[prim, 1, 0], u * vertices[prim, 1, 1], u * vertices[prim, 1, 2])
    t2 = (v * vertices[prim, 2, 0], v * vertices[prim, 2, 1], v * vertices[prim, 2, 2])
    p = vec3.add(vec3.add(t0, t1), t2)
    p_error = (GAMMA7 * (abs(t0[0]) + abs(t1[0]) + abs(t2[0])), GAMMA7 * (abs(t0[1]) + abs(t1[1]) + abs(t2[1])),
               GAMMA7 * (abs(t0[2]) + abs(t1[2]) + abs(t2[2])))
    ng = vec3.row(normals, prim)
    front = vec3.dot(ng, wo) >= 0.0
    if not front:
        ng = vec3.neg(ng)
    ns = ng
    if smooth:
        c0, c1, c2 = corner_normals[prim, 0], corner_normals[prim, 1], corner_normals[prim, 2]
        n = (w * c0[0] + u * c1[0] + v * c2[0], w * c0[1] + u * c1[1] + v * c2[1],
             w * c0[2] + u * c1[2] + v * c2[2])
        n = vec3.normalize(n)
        if vec3.dot(n, ng) < 0.0:
            n = vec3.neg(n)
        if vec3.dot(n, n) > 0.0:
            ns = n
    return p, p_error, ng, ns, front


@kernel
def spawn_offset(p, p_error, ng):
    """geometry.spawn_offset: the push off the surface, dist ng (dist floored at a few ulps of |p|)."""
    dist = _SAFETY * (abs(ng[0]) * p_error[0] + abs(ng[1]) * p_error[1] + abs(ng[2]) * p_error[2])
    dist = max(dist, _REL_FLOOR * max(abs(p[0]), max(abs(p[1]), abs(p[2]))))
    return vec3.scale(ng, dist)


@kernel
def spawn_origin(p, offset, ng, w):
    """geometry.spawn_origin: p +- offset on the side of direction w, rounded to float32 (as Embree takes it)."""
    side = -1.0 if vec3.dot(ng, w) < 0.0 else 1.0
    return (np.float32(p[0] + offset[0] * side), np.float32(p[1] + offset[1] * side),
            np.float32(p[2] + offset[2] * side))


@kernel
def offset_origin(p, p_error, ng, w):
    """geometry.offset_origin: spawn_origin with the offset of (p, p_error, ng)."""
    return spawn_origin(p, spawn_offset(p, p_error, ng), ng, w)


@kernel
def is_finite3(a):
    return math.isfinite(a[0]) and math.isfinite(a[1]) and math.isfinite(a[2])
