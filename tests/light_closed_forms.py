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
    keep = W > 0
    y, W = y[keep], W[keep]
    normal = np.asarray(normal, float)
    E = np.zeros(len(p))
    step = max(1, 2_000_000 // len(W))                  # points per chunk: (chunk, Q) arrays of ~16 MB
    for k in range(0, len(p), step):
        v = y[None] - p[k:k + step, None]                # (P, Q, 3)
        t2 = np.einsum("pqk,pqk->pq", v, v)
        inv_t = 1.0 / np.sqrt(t2)
        cos_p = np.maximum(np.einsum("pqk,pk->pq", v, n[k:k + step]) * inv_t, 0.0)
        cos_l = np.maximum(-(v @ normal) * inv_t, 0.0)
        E[k:k + step] = radiance * np.sum(W * spread_factor(spread, cos_l) * cos_p * cos_l / t2, axis=1)
    return E


# --- Sidecar-driven analytic images (blend_scenes/light_*.json) ---------------------------------------------------

def euler_xyz(rotation):
    """Blender's XYZ Euler (radians) as a 3x3 rotation: R = Rz Ry Rx."""
    rx, ry, rz = rotation
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def light_irradiance(spec, p, n):
    """E (N,) at points p with normals n from one light described by a sidecar ``light`` block (Blender props)."""
    kind = spec["type"]
    c = np.asarray(spec["location"], float)
    R = euler_xyz(spec.get("rotation_euler", (0.0, 0.0, 0.0)))
    P = spec["energy"] * float(np.mean(spec.get("color", (1.0, 1.0, 1.0))))    # grey lights in the scenes
    if kind in ("POINT", "SPOT"):
        r = spec.get("radius", 0.0)
        I = P / (4 * np.pi)
        if kind == "SPOT":
            assert r == 0.0, "analytic spot with a radius is not a closed form"
            return spot(I, c, -R[:, 2], spec["spot_size"], spec["spot_blend"], p, n)
        if r == 0.0:
            return point(I, c, p, n)
        L = P / (4 * np.pi ** 2 * r * r)
        return facing_disk(L, c, r, p, n) if spec.get("soft_falloff", True) else sphere(L, c, r, p, n)
    if kind == "SUN":
        return sun(spec["energy"] * float(np.mean(spec.get("color", (1.0, 1.0, 1.0)))), R[:, 2], n)
    shape = spec.get("shape", "SQUARE")
    su = spec["size"]
    sv = spec["size"] if shape in ("SQUARE", "DISK") else spec["size_y"]
    ellipse = shape in ("DISK", "ELLIPSE")
    area = su * sv * (np.pi / 4 if ellipse else 1.0)
    L = P / (np.pi * area)
    spread = spec.get("spread", np.pi)
    if spread < np.pi:
        return area_quadrature(L, c, R[:, 0], R[:, 1], -R[:, 2], su, sv, p, n, spread=spread, ellipse=ellipse,
                               order=spec.get("quadrature_order", 200))
    if ellipse:
        phi = np.linspace(0, 2 * np.pi, 2048, endpoint=False)
        verts = c + np.outer(0.5 * su * np.cos(phi), R[:, 0]) + np.outer(0.5 * sv * np.sin(phi), R[:, 1])
    else:
        verts = rectangle_vertices(c, R[:, 0], R[:, 1], su, sv)
    return polygon(L, verts, p, n)


def floor_pixel_points(camera, resolution, subsamples):
    """Floor (z = 0) points under each pixel of a camera looking straight down -z with +y up:
    (H, W, s*s, 3) midpoints of an s x s grid over each pixel's footprint (a 1-px box filter), rows top first."""
    w, h = resolution
    height = camera["location"][2]
    t = np.tan(np.radians(camera["fov_deg"]) / 2) * height       # half extent of the view on the floor (x)
    th = t * h / w
    q = (np.arange(subsamples) + 0.5) / subsamples
    xs = (-1 + 2 * (np.arange(w)[:, None] + q[None]) / w) * t + camera["location"][0]   # (W, s)
    ys = (1 - 2 * (np.arange(h)[:, None] + q[None]) / h) * th + camera["location"][1]   # (H, s), top first
    X = np.broadcast_to(xs[None, :, None, :], (h, w, subsamples, subsamples))
    Y = np.broadcast_to(ys[:, None, :, None], (h, w, subsamples, subsamples))
    return np.stack([X, Y, np.zeros_like(X)], -1).reshape(h, w, subsamples * subsamples, 3)


def floor_radiance_image(sidecar, subsamples=4):
    """(H, W) analytic pixel values of a light scene: albedo / pi x the footprint-averaged floor irradiance."""
    pts = floor_pixel_points(sidecar["camera"], sidecar["resolution"], subsamples)
    h, w, s, _ = pts.shape
    flat = pts.reshape(-1, 3)
    E = light_irradiance(sidecar["light"], flat, np.tile([0.0, 0.0, 1.0], (len(flat), 1)))
    return sidecar["floor"]["albedo"] / np.pi * E.reshape(h, w, s).mean(axis=2)
