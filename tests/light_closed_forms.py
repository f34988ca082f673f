"""Closed-form irradiance of Blender's light types, independent of engine_core (no bpy, NumPy only).

Used by tests/core/test_lights.py and by blend_scenes/build_light_scenes.py (the analytic values in the sidecars).
Every function takes points p (N, 3) and unit receiver normals n (N, 3) and returns E (N,) in W/m^2 for a light
of unit colour; formulas hold while the whole light is above the receiver's horizon (as in the test scenes).
"""
import numpy as np


def _dot(a, b):
    return np.einsum("ij,ij->i", a, b)


def point(intensity, center, p, n):
    """Delta point light: E = I cos theta / d^2."""
    v = np.asarray(center, float) - p
    d2 = _dot(v, v)
    return intensity * np.maximum(_dot(v, n), 0.0) / d2 ** 1.5


def spot_mask(cos_axis, spot_size, spot_blend):
    """Blender/Cycles spot mask: smoothstep((c - cos(size/2)) / ((1 - cos(size/2)) blend)), hard edge if blend 0."""
    cos_half = np.cos(spot_size / 2.0)
    if spot_blend <= 0.0:
        return (cos_axis > cos_half).astype(float)
    x = np.clip((cos_axis - cos_half) / ((1.0 - cos_half) * spot_blend), 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def spot(intensity, center, axis, spot_size, spot_blend, p, n):
    """Delta spot light along unit ``axis``: E = I mask cos theta / d^2."""
    v = p - np.asarray(center, float)
    cos_axis = _dot(v / np.sqrt(_dot(v, v))[:, None], np.broadcast_to(axis, v.shape))
    return point(intensity, center, p, n) * spot_mask(cos_axis, spot_size, spot_blend)


def sphere(radiance, center, radius, p, n):
    """Uniform sphere of radiance L: E = L pi (r/d)^2 cos theta (the far field of I = L pi r^2), exact."""
    return point(radiance * np.pi * radius ** 2, center, p, n)


def facing_disk(radiance, center, radius, p, n):
    """A disk of radiance L facing p (Cycles' soft falloff): E = L pi r^2 cos theta / (d^2 + r^2)."""
    v = np.asarray(center, float) - p
    d2 = _dot(v, v)
    return radiance * np.pi * radius ** 2 * np.maximum(_dot(v, n), 0.0) / np.sqrt(d2) / (d2 + radius ** 2)


def sun(irradiance, toward_sun, n):
    """E = S cos theta for any angular size (while the disk is above the horizon)."""
    return irradiance * np.maximum(_dot(np.broadcast_to(toward_sun, n.shape), n), 0.0)


def polygon(radiance, vertices, p, n):
    """Lambert's formula for a Lambertian polygon (M, 3) of radiance L: E = L/2 |sum_i gamma_i n . unit(R_i x R_j)|."""
    e = np.zeros(len(p))
    verts = np.asarray(vertices, float)
    for i in range(len(verts)):
        a = verts[i] - p
        b = verts[(i + 1) % len(verts)] - p
        a /= np.sqrt(_dot(a, a))[:, None]
        b /= np.sqrt(_dot(b, b))[:, None]
        c = np.cross(a, b)
        gamma = np.arctan2(np.sqrt(_dot(c, c)), _dot(a, b))
        e += gamma * _dot(c / np.sqrt(_dot(c, c))[:, None], n)
    return radiance * 0.5 * np.abs(e)


def rectangle_vertices(center, u_axis, v_axis, size_u, size_v):
    c, u, v = (np.asarray(x, float) for x in (center, u_axis, v_axis))
    hu, hv = 0.5 * size_u * u, 0.5 * size_v * v
    return np.array([c - hu - hv, c + hu - hv, c + hu + hv, c - hu + hv])


def parallel_disk(radiance, disk_radius, height, rho):
    """A Lambertian disk of radius R parallel to the receiver at height h, receiver offset rho from its axis:
    E = pi L / 2 (1 - (h^2 + rho^2 - R^2) / sqrt((h^2 + rho^2 + R^2)^2 - 4 R^2 rho^2))."""
    h2, r2, q2 = height ** 2, disk_radius ** 2, np.asarray(rho, float) ** 2
    return 0.5 * np.pi * radiance * (1.0 - (h2 + q2 - r2) / np.sqrt((h2 + q2 + r2) ** 2 - 4.0 * r2 * q2))


def spread_factor(spread, cos_l):
    """Cycles' area spread factor (tan(s/2) - tan theta) / (tan(s/2) - s/2), clamped at 0; 1 for s = pi."""
    if spread >= np.pi:
        return np.ones_like(cos_l)
    h = spread / 2.0
    tan_l = np.sqrt(np.maximum(1.0 - cos_l ** 2, 0.0)) / np.maximum(cos_l, 1e-300)
    return np.maximum((np.tan(h) - tan_l) / (np.tan(h) - h), 0.0)


def area_quadrature(radiance, center, u_axis, v_axis, normal, size_u, size_v, p, n, spread=np.pi, ellipse=False,
                    order=64):
    """E at p (N, 3) from a one-sided area light (emitting along ``normal``) by Gauss-Legendre quadrature over it:
    E = int L spread(theta_l) cos theta_p cos theta_l / t^2 dA. For spread < pi and ellipses."""
    x, w = np.polynomial.legendre.leggauss(order)
    U, V = np.meshgrid(0.5 * x, 0.5 * x, indexing="ij")
    W = np.outer(w, w).ravel() * 0.25 * size_u * size_v
    U, V = U.ravel(), V.ravel()
    if ellipse:
        W = W * ((2 * U) ** 2 + (2 * V) ** 2 <= 1.0)      # crude at the rim: use a high order
    y = np.asarray(center, float) + np.outer(U * size_u, u_axis) + np.outer(V * size_v, v_axis)   # (Q, 3)
    E = np.zeros(len(p))
    for k in range(len(p)):
        v = y - p[k]
        t2 = _dot(v, v)
        w_dir = v / np.sqrt(t2)[:, None]
        cos_p = np.maximum(w_dir @ n[k], 0.0)
        cos_l = np.maximum(-(w_dir @ np.asarray(normal, float)), 0.0)
        E[k] = radiance * np.sum(W * spread_factor(spread, cos_l) * cos_p * cos_l / t2)
    return E
