"""The world as a light at infinity: a constant radiance, or an equirectangular image times a strength.

Directions map to the image as Blender's Environment Texture does (equirectangular, +X at the image center,
u = 0.5 - atan2(y, x) / (2 pi), v = 0.5 + asin(z) / pi, v measured up from the bottom row); radiance is looked
up with bilinear filtering, like the node's Linear interpolation. For light sampling the image is a piecewise-
constant density over pixels, proportional to luminance x sin(theta) (rows near the poles cover less solid angle):
a row is picked from the marginal CDF, a column from that row's conditional CDF, then a point uniformly inside the
pixel. Its solid-angle pdf is  p(w) = P_pixel W H / (2 pi^2 sin theta).  A constant world is sampled uniformly over
the sphere, p(w) = 1 / (4 pi).

The image's vector input (a Mapping node before the Environment Texture: the HDRI rotated, scaled) is a linear map
A of directions, ``map_from_world``: the map is read at m = A d / |A d|. Sampling draws m in map space from the
density above and returns d = A^-1 m / |A^-1 m|; the solid-angle Jacobian of d -> m is |det A| / |A d|^3, so
p(d) = p_map(m) |det A| / |A d|^3 (a rotation: p(d) = p_map(m), unchanged).
"""
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..vec import LUMINANCE

_SIN_FLOOR = 1e-12


@dataclass
class World:
    radiance: np.ndarray          # (3,) float64 constant radiance (used when image is None), W sr⁻¹ m⁻²
    image: np.ndarray = None      # (H, W, 3) float64 linear radiance texels (strength applied), row 0 = top
    # sampling tables (built by build_world)
    row_cdf: np.ndarray = None    # (H,) inclusive marginal CDF over rows
    col_cdf: np.ndarray = None    # (H, W) inclusive conditional CDFs, each ending at 1 (rows of zero weight: uniform)
    pixel_p: np.ndarray = None    # (H, W) probability of each pixel
    map_from_world: np.ndarray = None   # (3, 3) linear map of lookup directions (Mapping), None: the identity

    @cached_property
    def black(self):
        """No radiance anywhere (computed once: the world does not change during a render)."""
        if self.image is None:
            return not np.any(self.radiance > 0.0)
        return not np.any(self.image > 0.0)

    def mean_luminance(self):
        """Average luminance over the sphere (solid-angle weighted); for light selection."""
        if self.image is None:
            return float(self.radiance @ LUMINANCE)
        h = self.image.shape[0]
        sin_t = np.sin((np.arange(h) + 0.5) / h * np.pi)
        lum = self.image @ LUMINANCE
        return float(np.sum(lum * sin_t[:, None]) / (np.sum(sin_t) * self.image.shape[1]))


def build_world(radiance, image=None, map_from_world=None):
    """A World; ``image`` (H, W, 3) linear radiance (non-finite or negative texels are zeroed); ``map_from_world``
    (3, 3) the linear map of lookup directions into the image's space (invertible; None or the identity: none)."""
    radiance = np.maximum(np.nan_to_num(np.asarray(radiance, np.float64).reshape(3), posinf=0.0), 0.0)
    if image is None:
        return World(radiance=radiance)
    world = _build_image_world(radiance, image)
    if map_from_world is not None:
        a = np.asarray(map_from_world, np.float64).reshape(3, 3)
        if not np.allclose(a, np.eye(3), rtol=0.0, atol=1e-12):
            world.map_from_world = a
    return world


def _build_image_world(radiance, image):
    image = np.asarray(image, np.float64)[..., :3]
    image = np.where(np.isfinite(image) & (image > 0.0), image, 0.0)
    h, w = image.shape[:2]
    sin_t = np.sin((np.arange(h) + 0.5) / h * np.pi)
    weight = (image @ LUMINANCE) * sin_t[:, None]
    total = weight.sum()
    if total <= 0.0:
        return World(radiance=np.zeros(3), image=image, row_cdf=np.linspace(1 / h, 1, h),
                     col_cdf=np.tile(np.linspace(1 / w, 1, w), (h, 1)), pixel_p=np.zeros((h, w)))
    row_w = weight.sum(axis=1)
    row_cdf = np.cumsum(row_w) / total
    row_cdf[-1] = 1.0
    safe = np.where(row_w > 0.0, row_w, 1.0)[:, None]
    col_cdf = np.where(row_w[:, None] > 0.0, np.cumsum(weight, axis=1) / safe,
                       np.linspace(1 / w, 1, w)[None, :])
    col_cdf[:, -1] = 1.0
    return World(radiance=radiance, image=image, row_cdf=row_cdf, col_cdf=col_cdf, pixel_p=weight / total)


def direction_to_uv(d):
    """Equirectangular (u, v) in [0, 1) of unit directions d (N, 3); v = 0 at the bottom (z = -1)."""
    u = 0.5 - np.arctan2(d[:, 1], d[:, 0]) / (2.0 * np.pi)
    v = 0.5 + np.arcsin(np.clip(d[:, 2], -1.0, 1.0)) / np.pi
    return np.mod(u, 1.0), np.clip(v, 0.0, 1.0)


def uv_to_direction(u, v):
    phi = (0.5 - u) * 2.0 * np.pi
    theta = (1.0 - v) * np.pi                     # polar angle from +z
    sin_t = np.sin(theta)
    return np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), np.cos(theta)], axis=-1)


def _to_map(world, d):
    """Directions d (N, 3) in the image's space: (unit m (N, 3), |A d| (N,)); A the identity without a mapping."""
    if world.map_from_world is None:
        return d, np.ones(len(d))
    m = np.asarray(d, np.float64) @ world.map_from_world.T
    length = np.sqrt(np.einsum("ij,ij->i", m, m))
    safe = np.where(length > 0.0, length, 1.0)
    return m / safe[:, None], length


def eval_radiance(world, d):
    """Radiance arriving from directions d (N, 3) unit: (N, 3) float64 (bilinear texel lookup at A d)."""
    if world.image is None:
        return np.broadcast_to(world.radiance, (len(d), 3)).copy()
    h, w = world.image.shape[:2]
    u, v = direction_to_uv(_to_map(world, d)[0])
    x = u * w - 0.5                               # texel centers at integer + 0.5
    y = (1.0 - v) * h - 0.5                       # row 0 is the top of the image
    x0 = np.floor(x)
    y0 = np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    xi0, xi1 = np.mod(x0, w).astype(np.int64), np.mod(x0 + 1, w).astype(np.int64)   # wraps in longitude
    yi0, yi1 = np.clip(y0, 0, h - 1).astype(np.int64), np.clip(y0 + 1, 0, h - 1).astype(np.int64)
    img = world.image
    top = img[yi0, xi0] * (1 - fx) + img[yi0, xi1] * fx
    bottom = img[yi1, xi0] * (1 - fx) + img[yi1, xi1] * fx
    return top * (1 - fy) + bottom * fy


def sample(world, u):
    """Directions toward the world: (wi (N, 3), radiance (N, 3), pdf (N,)) for u (N, 2) uniform."""
    u = np.asarray(u, np.float64)
    if world.image is None:
        z = 1.0 - 2.0 * u[:, 0]
        r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
        phi = 2.0 * np.pi * u[:, 1]
        wi = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)
        return wi, eval_radiance(world, wi), np.full(len(u), 1.0 / (4.0 * np.pi))
    h, w = world.pixel_p.shape
    row = np.minimum(np.searchsorted(world.row_cdf, u[:, 0], side="right"), h - 1)
    row_lo = np.where(row > 0, world.row_cdf[np.maximum(row - 1, 0)], 0.0)
    row_p = world.row_cdf[row] - row_lo
    u_row = np.clip((u[:, 0] - row_lo) / np.where(row_p > 0, row_p, 1.0), 0.0, 1.0 - 1e-12)  # reused inside
    flat = (world.col_cdf + np.arange(h)[:, None]).ravel()       # monotone: row index + conditional CDF
    col = np.minimum(np.searchsorted(flat, row + u[:, 1], side="right") - row * w, w - 1)
    col_lo = np.where(col > 0, world.col_cdf[row, np.maximum(col - 1, 0)], 0.0)
    col_p = world.col_cdf[row, col] - col_lo
    u_col = np.clip((u[:, 1] - col_lo) / np.where(col_p > 0, col_p, 1.0), 0.0, 1.0 - 1e-12)
    tex_u = (col + u_col) / w
    tex_v = 1.0 - (row + u_row) / h
    wi = uv_to_direction(tex_u, tex_v)                             # in map space
    if world.map_from_world is not None:
        wi = wi @ np.linalg.inv(world.map_from_world).T
        wi = wi / np.sqrt(np.einsum("ij,ij->i", wi, wi))[:, None]
    return wi, eval_radiance(world, wi), pdf(world, wi)


def pdf(world, d):
    """Solid-angle pdf of ``sample`` for directions d (N, 3)."""
    if world.image is None:
        return np.full(len(d), 1.0 / (4.0 * np.pi))
    h, w = world.pixel_p.shape
    m, length = _to_map(world, d)
    u, v = direction_to_uv(m)
    col = np.minimum((u * w).astype(np.int64), w - 1)
    row = np.minimum(((1.0 - v) * h).astype(np.int64), h - 1)
    sin_t = np.sqrt(np.maximum(0.0, 1.0 - np.clip(m[:, 2], -1, 1) ** 2))
    p = world.pixel_p[row, col] * (w * h) / (2.0 * np.pi * np.pi * np.maximum(sin_t, _SIN_FLOOR))
    if world.map_from_world is not None:                         # the Jacobian |det A| / |A d|^3 (module doc)
        det = abs(float(np.linalg.det(world.map_from_world)))
        p = p * det / np.maximum(length, 1e-300) ** 3
    return np.where((sin_t > _SIN_FLOOR) & (length > 0.0), p, 0.0)
