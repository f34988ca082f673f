"""The world per row (lights/world.py): a constant radiance, or an equirectangular image with importance sampling.

Directions map to the image as Blender's Environment Texture: u = 0.5 - atan2(y, x) / (2 pi), v = 0.5 + asin(z)
/ pi (v up from the bottom row), bilinear lookups. Sampling: a row from the marginal CDF, a column from that row's
conditional CDF, a point uniform in the pixel; pdf = P_pixel W H / (2 pi^2 sin theta) per sr. A constant world:
the uniform sphere, pdf = 1 / (4 pi) per sr.

A Mapping before the texture is a linear map A of lookup directions (map_from_world): the image is read at
m = A d / |A d|; a sample m gives d = A^-1 m / |A^-1 m| and p(d) = p_map(m) |det A| / |A d|^3 per sr.

The functions take the world's record ``wd`` (kernels/lights.py WorldArrays): image (H, W, 3), cells (H, W, 2)
= (conditional CDF, pixel probability), row_cdf (H,), and scalars and tuples (radiance, A, A^-1, |det A|).
"""
import math

import numpy as np

from . import vec3
from .jit import kernel
from .lights_point import uniform_sphere

SIN_FLOOR = 1e-12


@kernel
def _apply(m, w):
    """m @ w for a 3 x 3 matrix m given row-major as a 9-tuple."""
    return (m[0] * w[0] + m[1] * w[1] + m[2] * w[2],
            m[3] * w[0] + m[4] * w[1] + m[5] * w[2],
            m[6] * w[0] + m[7] * w[1] + m[8] * w[2])


@kernel
def _to_map(wd, d):
    """d in the image's space: (unit m, |A d|); A the identity without a mapping."""
    if not wd.has_map:
        return d, 1.0
    m = _apply(wd.map, d)
    length = vec3.length(m)
    safe = length if length > 0.0 else 1.0
    return (m[0] / safe, m[1] / safe, m[2] / safe), length


@kernel
def direction_to_uv(d):
    """Equirectangular (u, v) in [0, 1] of a unit direction; v = 0 at the bottom (z = -1)."""
    u = 0.5 - math.atan2(d[1], d[0]) / (2.0 * np.pi)
    v = 0.5 + math.asin(min(max(d[2], -1.0), 1.0)) / np.pi
    return np.mod(u, 1.0), min(max(v, 0.0), 1.0)


@kernel
def uv_to_direction(u, v):
    phi = (0.5 - u) * 2.0 * np.pi
    theta = (1.0 - v) * np.pi                     # polar angle from +z
    sin_t = math.sin(theta)
    return (sin_t * math.cos(phi), sin_t * math.sin(phi), math.cos(theta))


@kernel
def _unit(a):
    """a / |a| (no zero guard, as world.sample)."""
    n = vec3.length(a)
    return (a[0] / n, a[1] / n, a[2] / n)


@kernel
def _wrap(i, w):
    """i mod w for an integer-valued float (longitude wraps)."""
    j = int(i) % w
    return j + w if j < 0 else j


@kernel
def eval_radiance(wd, d):
    """Radiance arriving from unit direction d: the constant, or the bilinear texel lookup at A d."""
    if not wd.has_image:
        return wd.radiance
    img = wd.image
    h, w = img.shape[0], img.shape[1]
    u, v = direction_to_uv(_to_map(wd, d)[0])
    x = u * w - 0.5                               # texel centres at integer + 0.5
    y = (1.0 - v) * h - 0.5                       # row 0 is the top
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = x - x0, y - y0
    xi0, xi1 = _wrap(x0, w), _wrap(x0 + 1, w)
    yi0, yi1 = int(min(max(y0, 0.0), h - 1.0)), int(min(max(y0 + 1, 0.0), h - 1.0))
    return (_bilinear(img, yi0, yi1, xi0, xi1, fx, fy, 0), _bilinear(img, yi0, yi1, xi0, xi1, fx, fy, 1),
            _bilinear(img, yi0, yi1, xi0, xi1, fx, fy, 2))


@kernel
def _bilinear(img, yi0, yi1, xi0, xi1, fx, fy, c):
    top = img[yi0, xi0, c] * (1 - fx) + img[yi0, xi1, c] * fx
    bottom = img[yi1, xi0, c] * (1 - fx) + img[yi1, xi1, c] * fx
    return top * (1 - fy) + bottom * fy


@kernel
def count_le(cdf, u):
    """#{i: cdf[i] <= u} for an ascending 1-D cdf (np.searchsorted(cdf, u, side='right'))."""
    lo, hi = 0, cdf.shape[0]
    while lo < hi:
        mid = (lo + hi) >> 1
        if cdf[mid] <= u:
            lo = mid + 1
        else:
            hi = mid
    return lo


@kernel
def count_le_row(cells, row, u):
    """#{c: row + col_cdf[row, c] <= row + u} (col_cdf = cells[..., 0]): world.sample's search of the flattened
    row-offset CDF."""
    base = float(row)
    key = base + u
    lo, hi = 0, cells.shape[1]
    while lo < hi:
        mid = (lo + hi) >> 1
        if base + cells[row, mid, 0] <= key:
            lo = mid + 1
        else:
            hi = mid
    return lo


@kernel
def sample(wd, u0, u1):
    """(wi, Le, pdf per sr) of a direction toward the world (the world's own pdf, no selection probability)."""
    if not wd.has_image:
        wi = uniform_sphere(u0, u1)
        return wi, wd.radiance, 1.0 / (4.0 * np.pi)
    row_cdf, cells = wd.row_cdf, wd.cells
    h, w = cells.shape[0], cells.shape[1]
    row = min(count_le(row_cdf, u0), h - 1)
    row_lo = row_cdf[row - 1] if row > 0 else 0.0
    row_p = row_cdf[row] - row_lo
    u_row = min(max((u0 - row_lo) / (row_p if row_p > 0 else 1.0), 0.0), 1.0 - 1e-12)
    col = min(count_le_row(cells, row, u1), w - 1)
    col_lo = cells[row, col - 1, 0] if col > 0 else 0.0
    col_p = cells[row, col, 0] - col_lo
    u_col = min(max((u1 - col_lo) / (col_p if col_p > 0 else 1.0), 0.0), 1.0 - 1e-12)
    wi = uv_to_direction((col + u_col) / w, 1.0 - (row + u_row) / h)     # in map space
    if wd.has_map:
        wi = _unit(_apply(wd.map_inv, wi))
    return wi, eval_radiance(wd, wi), pdf(wd, wi)


@kernel
def pdf(wd, d):
    """Solid-angle pdf (per sr) of ``sample`` for the unit direction d."""
    if not wd.has_image:
        return 1.0 / (4.0 * np.pi)
    cells = wd.cells
    h, w = cells.shape[0], cells.shape[1]
    m, length = _to_map(wd, d)
    u, v = direction_to_uv(m)
    col = min(int(u * w), w - 1)
    row = min(int((1.0 - v) * h), h - 1)
    mz = min(max(m[2], -1.0), 1.0)
    sin_t = math.sqrt(max(0.0, 1.0 - mz * mz))
    if not (sin_t > SIN_FLOOR and length > 0.0):
        return 0.0
    p = cells[row, col, 1] * float(w * h) / (2.0 * np.pi * np.pi * max(sin_t, SIN_FLOOR))
    if wd.has_map:                                # the Jacobian |det A| / |A d|^3
        p = p * wd.det / max(length, 1e-300) ** 3.0
    return p
