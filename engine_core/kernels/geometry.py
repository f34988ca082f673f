"""Hit points, normals and spawned ray origins (geometry.py) per row: the same float64 arithmetic on the float32
vertices, the same error bound and push off the surface."""
import math

import numpy as np

from ..geometry import GAMMA7, _REL_FLOOR, _SAFETY
from . import vec3
from .jit import kernel, step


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
    p, p_error = _interpolated(t0, t1, t2)
    c0, c1, c2 = _ZERO, _ZERO, _ZERO
    if smooth:
        c0, c1, c2 = vec3.row(corner_normals[prim], 0), vec3.row(corner_normals[prim], 1), \
            vec3.row(corner_normals[prim], 2)
    return _oriented(p, p_error, vec3.row(normals, prim), smooth, c0, c1, c2, u, v, w, wo)


@kernel
def instance_surface(vertices, normals, corner_normals, smooth, row, xf, copy, b1, b2, wo):
    """``surface`` for a hit on a placed copy (accel's Instanced): row the prototype's triangle in its object-space
    arrays, xf (N', 3, 4) float32 the copies' rebased world_from_object matrices (M | t), copy the one hit.

    The corners are moved to world space in float64 (M v + t) and the hit interpolated there, as on written-out
    triangles. ng is cof(M) n, the normal of the moved triangle with its winding (a mirroring copy turns it, as the
    cross product of its world-space edges would); corner normals move by cof(M) too (the inverse transpose up to
    the scale, which normalising removes; their side is ng's). Embree intersects in object space after moving the
    ray there in float32, so p_error also bounds that rounding: a few float32 ulps of |p| + |t|, times the
    matrix's condition number.
    """
    m = xf[copy]
    a = (np.float64(m[0, 0]), np.float64(m[1, 0]), np.float64(m[2, 0]))     # the columns of M
    b = (np.float64(m[0, 1]), np.float64(m[1, 1]), np.float64(m[2, 1]))
    c = (np.float64(m[0, 2]), np.float64(m[1, 2]), np.float64(m[2, 2]))
    t = (np.float64(m[0, 3]), np.float64(m[1, 3]), np.float64(m[2, 3]))
    u, v = np.float64(b1), np.float64(b2)
    w = 1.0 - u - v
    p0 = _moved(a, b, c, t, vertices[row, 0])
    p1 = _moved(a, b, c, t, vertices[row, 1])
    p2 = _moved(a, b, c, t, vertices[row, 2])
    p, p_error = _interpolated(vec3.scale(p0, w), vec3.scale(p1, u), vec3.scale(p2, v))
    bc, ca, ab = vec3.cross(b, c), vec3.cross(c, a), vec3.cross(a, b)       # the columns of cof(M)
    # Embree's float32 inverse of M moves the ray: its rounding grows with M's condition |M| |M^-1| (inf-norms;
    # M^-1 = cof(M)^T / det), 1 to 3 for a turn and a uniform scale, more for a shear
    norm_m = max(abs(a[0]) + abs(b[0]) + abs(c[0]), max(abs(a[1]) + abs(b[1]) + abs(c[1]),
                                                        abs(a[2]) + abs(b[2]) + abs(c[2])))
    norm_cof = max(_norm1(bc), max(_norm1(ca), _norm1(ab)))
    det = abs(vec3.dot(a, bc))
    condition = norm_m * norm_cof / det if det > 0.0 else 1.0
    reach = _F32_ULPS * condition * (max(abs(p[0]), max(abs(p[1]), abs(p[2])))
                                     + max(abs(t[0]), max(abs(t[1]), abs(t[2]))))
    p_error = (p_error[0] + reach, p_error[1] + reach, p_error[2] + reach)
    ng = vec3.normalize(_cofactor(bc, ca, ab, vec3.row(normals, row)))
    c0, c1, c2 = _ZERO, _ZERO, _ZERO
    if smooth:
        c0 = vec3.normalize(_cofactor(bc, ca, ab, vec3.row(corner_normals[row], 0)))
        c1 = vec3.normalize(_cofactor(bc, ca, ab, vec3.row(corner_normals[row], 1)))
        c2 = vec3.normalize(_cofactor(bc, ca, ab, vec3.row(corner_normals[row], 2)))
    return _oriented(p, p_error, ng, smooth, c0, c1, c2, u, v, w, wo)


_ZERO = (0.0, 0.0, 0.0)
_F32_ULPS = 4.0 * 2.0 ** -24      # four float32 roundings of a coordinate, relative


@step
def _norm1(x):
    return abs(x[0]) + abs(x[1]) + abs(x[2])


@step
def _moved(a, b, c, t, corner):
    x, y, z = np.float64(corner[0]), np.float64(corner[1]), np.float64(corner[2])
    return (a[0] * x + b[0] * y + c[0] * z + t[0], a[1] * x + b[1] * y + c[1] * z + t[1],
            a[2] * x + b[2] * y + c[2] * z + t[2])


@step
def _cofactor(bc, ca, ab, n):
    return (bc[0] * n[0] + ca[0] * n[1] + ab[0] * n[2], bc[1] * n[0] + ca[1] * n[1] + ab[1] * n[2],
            bc[2] * n[0] + ca[2] * n[1] + ab[2] * n[2])


@step
def _interpolated(t0, t1, t2):
    """p = t0 + t1 + t2 (the weighted corners) and its error bound per axis (geometry.py)."""
    p = vec3.add(vec3.add(t0, t1), t2)
    p_error = (GAMMA7 * (abs(t0[0]) + abs(t1[0]) + abs(t2[0])), GAMMA7 * (abs(t0[1]) + abs(t1[1]) + abs(t2[1])),
               GAMMA7 * (abs(t0[2]) + abs(t1[2]) + abs(t2[2])))
    return p, p_error


@step
def _oriented(p, p_error, ng, smooth, c0, c1, c2, u, v, w, wo):
    """(p, p_error, ng, ns, front): ng turned to wo's side, ns the corner normals interpolated on its side."""
    front = vec3.dot(ng, wo) >= 0.0
    if not front:
        ng = vec3.neg(ng)
    ns = ng
    if smooth:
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
