"""Warps from the unit square to directions, each paired with its pdf (pbrt's sample_x / x_pdf convention).

Directions are in the local shading frame (z = normal) unless the name says otherwise; pdfs are per unit solid angle.
"""
import numpy as np

INV_PI = 1.0 / np.pi


def sample_concentric_disk(u):
    """Shirley-Chiu concentric map of u in [0,1)^2, shape (N, 2), to the unit disk; (N, 2) float64, area-preserving."""
    a = 2.0 * np.asarray(u, dtype=np.float64) - 1.0
    ax, ay = a[:, 0], a[:, 1]
    use_x = np.abs(ax) > np.abs(ay)
    safe_x = np.where(ax == 0.0, 1.0, ax)
    safe_y = np.where(ay == 0.0, 1.0, ay)
    r = np.where(use_x, ax, ay)
    theta = np.where(use_x, (np.pi / 4.0) * (ay / safe_x), (np.pi / 2.0) - (np.pi / 4.0) * (ax / safe_y))
    r = np.where((ax == 0.0) & (ay == 0.0), 0.0, r)
    return np.stack([r * np.cos(theta), r * np.sin(theta)], axis=-1)


def sample_cosine_hemisphere(u):
    """Malley's method: a cosine-weighted direction about +z; (N, 3) float64, z >= 0.

    pdf(w) = cos(theta) / pi per steradian (cosine_hemisphere_pdf).
    """
    d = sample_concentric_disk(u)
    z = np.sqrt(np.maximum(0.0, 1.0 - d[:, 0] * d[:, 0] - d[:, 1] * d[:, 1]))
    return np.concatenate([d, z[:, None]], axis=-1)


def cosine_hemisphere_pdf(cos_theta):
    """Solid-angle pdf of sample_cosine_hemisphere: max(cos, 0) / pi."""
    return np.maximum(cos_theta, 0.0) * INV_PI


def orthonormal_basis(n):
    """Two tangents (s, t) completing unit normals n (N, 3) to a right-handed frame (Duff et al. 2017, branchless)."""
    nx, ny, nz = n[:, 0], n[:, 1], n[:, 2]
    sign = np.where(nz >= 0.0, 1.0, -1.0)
    a = -1.0 / (sign + nz)
    b = nx * ny * a
    s = np.stack([1.0 + sign * nx * nx * a, sign * b, -sign * nx], axis=-1)
    t = np.stack([b, sign + ny * ny * a, -ny], axis=-1)
    return s, t


def to_world(local, n):
    """Rotate local directions (N, 3), z along n, into the frame of unit normals n (N, 3)."""
    s, t = orthonormal_basis(n)
    return local[:, 0:1] * s + local[:, 1:2] * t + local[:, 2:3] * n
