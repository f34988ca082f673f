"""Image texture kernels: images sampled as Cycles samples them.

Image texture (Cycles' svm_image_texture): texel centres at ((i + 1/2) / W, (j + 1/2) / H), row 0 at v = 0
(Blender's pixel order, bottom to top). The stored texels are interpolated first (Closest: the texel under the
point; Linear: bilinear; Cubic: the uniform cubic B-spline over 4 x 4 texels, as Cycles' cubic is), then the
colour is un-premultiplied where the Alpha output is used, then an 8-bit sRGB image (kept in sRGB, as Cycles keeps
it) is decoded to linear. Extension: Repeat wraps, Extend clamps to the edge texel, Clip reads transparent black
texels outside the image (so a filtered lookup fades out over half a texel past the edge, as Cycles'), Mirror reflects.
A missing image reads magenta (1, 0, 1, 1), as in Cycles.
"""
from dataclasses import dataclass

import numpy as np

from .expr import kernel

MISSING_RGBA = np.array([1.0, 0.0, 1.0, 1.0])


@dataclass
class Image:
    """Texels of one image as the lookup reads them."""
    name: str
    texels: np.ndarray        # (H, W, 4) float32, associated (premultiplied) alpha; sRGB-encoded when ``srgb``
    srgb: bool = False        # texels are sRGB-encoded (8-bit sRGB images): decoded after interpolation
    is_data: bool = False     # Non-Color, channel-packed or ignored alpha: never un-premultiplied

    def __repr__(self):
        return f"Image({self.name!r}, {self.texels.shape[1]}x{self.texels.shape[0]})"


@dataclass
class TiledImage:
    """A UDIM image: one Image per tile number (1001, 1002, ...), in the image's tile order."""
    name: str
    tiles: dict               # tile number -> Image

    def __repr__(self):
        return f"TiledImage({self.name!r}, tiles {sorted(self.tiles)})"


def srgb_to_linear(c):
    """The sRGB decoding curve (IEC 61966-2-1), for c in [0, 1] (and beyond, mirrored for c < 0)."""
    c = np.asarray(c, np.float64)
    a = np.abs(c)
    out = np.where(a <= 0.04045, a / 12.92, ((a + 0.055) / 1.055) ** 2.4)
    return np.copysign(out, c)


def _wrap(i, n, extension):
    """Texel indices i (any integers) -> valid indices, and a mask of the texels that exist (Clip: inside only)."""
    if extension == 'REPEAT':
        return np.mod(i, n), None
    if extension == 'MIRROR':
        period = np.mod(i, 2 * n)
        return np.where(period < n, period, 2 * n - 1 - period), None
    inside = (i >= 0) & (i < n)
    return np.clip(i, 0, n - 1), (inside if extension == 'CLIP' else None)


def _fetch(texels, ix, iy, extension):
    h, w = texels.shape[:2]
    x, mx = _wrap(ix, w, extension)
    y, my = _wrap(iy, h, extension)
    value = texels[y, x].astype(np.float64)
    if mx is not None:
        value = value * (mx & my)[..., None]
    return value


def _bspline(t):
    """Uniform cubic B-spline weights of the four texels around fractional position t (N,): (N, 4)."""
    t2, t3 = t * t, t * t * t
    return np.stack([(1.0 - t) ** 3 / 6.0, (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0,
                     (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0, t3 / 6.0], axis=-1)


def lookup(image, uv, interpolation='Linear', extension='REPEAT'):
    """The image's stored RGBA at texture coordinates uv (N, 2): (N, 4) float64, before alpha and colour space."""
    texels = image.texels
    h, w = texels.shape[:2]
    u, v = uv[:, 0] * w, uv[:, 1] * h
    if interpolation == 'Closest':
        value = _fetch(texels, np.floor(u).astype(np.int64), np.floor(v).astype(np.int64), extension)
    elif interpolation == 'Cubic':
        x, y = u - 0.5, v - 0.5
        ix, iy = np.floor(x), np.floor(y)
        wx, wy = _bspline(x - ix), _bspline(y - iy)
        ix, iy = ix.astype(np.int64), iy.astype(np.int64)
        value = np.zeros((len(uv), 4))
        for j in range(4):
            for i in range(4):
                value += (wx[:, i] * wy[:, j])[:, None] * _fetch(texels, ix + i - 1, iy + j - 1, extension)
    else:                                           # Linear (and Smart: Cycles renders it as Linear)
        x, y = u - 0.5, v - 0.5
        ix, iy = np.floor(x), np.floor(y)
        fx, fy = (x - ix)[:, None], (y - iy)[:, None]
        ix, iy = ix.astype(np.int64), iy.astype(np.int64)
        value = ((1.0 - fy) * ((1.0 - fx) * _fetch(texels, ix, iy, extension) + fx * _fetch(texels, ix + 1, iy,
                                                                                            extension))
                 + fy * ((1.0 - fx) * _fetch(texels, ix, iy + 1, extension)
                         + fx * _fetch(texels, ix + 1, iy + 1, extension)))
    return value


def _read(image, uv, interpolation, extension, unassociate):
    """One image's RGBA at uv (N, 2) in scene linear: interpolate, un-premultiply, decode sRGB (Cycles' order)."""
    rgba = lookup(image, uv, interpolation, extension)
    if unassociate and not image.is_data:
        a = rgba[:, 3]
        partial = (a != 1.0) & (a != 0.0)
        if partial.any():
            rgba[partial, :3] /= a[partial, None]
    if image.srgb:
        rgba[:, :3] = srgb_to_linear(rgba[:, :3])
    return rgba


def sample(image, uv, interpolation='Linear', extension='REPEAT', unassociate=False):
    """RGBA (N, 4) of an Image, a TiledImage (the tile under each point) or None (magenta) at uv (N, 2)."""
    if image is None:
        return np.broadcast_to(MISSING_RGBA, (len(uv), 4)).copy()
    if not isinstance(image, TiledImage):
        return _read(image, uv, interpolation, extension, unassociate)
    rgba = np.broadcast_to(MISSING_RGBA, (len(uv), 4)).copy()
    tx, ty = np.trunc(uv[:, 0]), np.trunc(uv[:, 1])
    valid = np.isfinite(tx) & np.isfinite(ty) & (tx >= 0) & (ty >= 0) & (tx < 10)
    number = np.where(valid, 1001 + np.where(valid, tx, 0) + 10 * np.where(valid, ty, 0), -1)
    for tile_number, tile in image.tiles.items():          # a loop over tiles, not over points
        rows = np.flatnonzero(number == tile_number)
        if len(rows):
            local = uv[rows] - np.stack([tx[rows], ty[rows]], axis=-1)
            rgba[rows] = _read(tile, local, interpolation, extension, unassociate)
    return rgba


def map_to_sphere(co):
    """Cycles' map_to_sphere of points co (N, 3) (already remapped to [-1, 1]): (N, 2)."""
    x, y, z = co[:, 0], co[:, 1], co[:, 2]
    l2 = x * x + y * y + z * z
    on_axis = (x == 0.0) & (y == 0.0)
    u = np.where(on_axis, 0.0, 0.5 - np.arctan2(x, y) / (2.0 * np.pi))
    length = np.sqrt(np.where(l2 > 0.0, l2, 1.0))
    v = 1.0 - np.arccos(np.clip(z / length, -1.0, 1.0)) / np.pi
    return np.stack([np.where(l2 > 0.0, u, 0.0), np.where(l2 > 0.0, v, 0.0)], axis=-1)


def map_to_tube(co):
    """Cycles' map_to_tube of points co (N, 3) (already remapped to [-1, 1]): (N, 2)."""
    x, y, z = co[:, 0], co[:, 1], co[:, 2]
    length = np.sqrt(x * x + y * y)
    ok = length > 0.0
    safe = np.where(ok, length, 1.0)
    u = (1.0 - np.arctan2(x / safe, y / safe) / np.pi) * 0.5
    v = (z + 1.0) * 0.5
    return np.stack([np.where(ok, u, 0.0), np.where(ok, v, 0.0)], axis=-1)


def projected_uv(vector, projection):
    """Texture coordinates (N, 2) of the vectors (N, 3) by the node's projection (Flat, Sphere, Tube)."""
    if projection == 'SPHERE':
        return map_to_sphere((vector - 0.5) * 2.0)
    if projection == 'TUBE':
        return map_to_tube((vector - 0.5) * 2.0)
    return vector[:, :2]


@kernel("tex.image")
def image_texture(ctx, vector, image, interpolation, extension, unassociate, projection='FLAT'):
    """Image Texture (Flat, Sphere or Tube projection): RGBA (N, 4) in scene-linear, Cycles' order of operations
    (module doc)."""
    vector = np.asarray(vector, np.float64)
    single = vector.ndim == 1
    uv = projected_uv(vector.reshape(-1, 3), projection)
    rgba = sample(image, uv, interpolation, extension, unassociate)
    return rgba[0] if single else rgba


def box_weights(normal, blend):
    """Cycles' box-projection weights (N, 3) of the X, Y and Z faces for object-space normals (N, 3)."""
    n = np.abs(normal)
    total = n.sum(axis=1)
    n = n / np.where(total > 0.0, total, 1.0)[:, None]
    nx, ny, nz = n[:, 0], n[:, 1], n[:, 2]
    limit = 0.5 * (1.0 + blend)
    w = np.zeros_like(n)
    pure_x = (nx > limit * (nx + ny)) & (nx > limit * (nx + nz))
    pure_y = ~pure_x & (ny > limit * (nx + ny)) & (ny > limit * (ny + nz))
    pure_z = ~pure_x & ~pure_y & (nz > limit * (nx + nz)) & (nz > limit * (ny + nz))
    rest = ~(pure_x | pure_y | pure_z)
    w[pure_x, 0] = 1.0
    w[pure_y, 1] = 1.0
    w[pure_z, 2] = 1.0
    if blend > 0.0:
        def ratio(a, b):
            s = a + b
            return np.clip((a / np.where(s > 0.0, s, 1.0) - 0.5 * (1.0 - blend)) / blend, 0.0, 1.0)
        xy = rest & (nz < (1.0 - limit) * (ny + nx))
        yz = rest & ~xy & (nx < (1.0 - limit) * (ny + nz))
        xz = rest & ~xy & ~yz & (ny < (1.0 - limit) * (nx + nz))
        three = rest & ~xy & ~yz & ~xz
        wx = ratio(nx, ny)
        w[xy, 0], w[xy, 1] = wx[xy], 1.0 - wx[xy]
        wy = ratio(ny, nz)
        w[yz, 1], w[yz, 2] = wy[yz], 1.0 - wy[yz]
        wx = ratio(nx, nz)
        w[xz, 0], w[xz, 2] = wx[xz], 1.0 - wx[xz]
        for axis in range(3):
            w[three, axis] = ((2.0 - limit) * n[three, axis] + (limit - 1.0)) / (2.0 * limit - 1.0)
    else:
        w[rest, 0] = 1.0                     # Cycles' fallback: no valid choice, one side
    return w


@kernel("tex.image_box")
def image_texture_box(ctx, vector, normal, image, interpolation, extension, unassociate, blend):
    """Image Texture, Box projection: RGBA (N, 4), three flat lookups weighed by box_weights (module doc)."""
    co = np.asarray(vector, np.float64).reshape(-1, 3)
    normal = np.broadcast_to(np.asarray(normal, np.float64).reshape(-1, 3), co.shape)
    if isinstance(image, TiledImage):
        image = next(iter(image.tiles.values()), None)
    w = box_weights(normal, float(blend))
    x, y, z = co[:, 0], co[:, 1], co[:, 2]
    faces = (np.stack([np.where(normal[:, 0] < 0.0, 1.0 - y, y), z], axis=-1),
             np.stack([np.where(normal[:, 1] > 0.0, 1.0 - x, x), z], axis=-1),
             np.stack([np.where(normal[:, 2] > 0.0, 1.0 - y, y), x], axis=-1))
    rgba = np.zeros((len(co), 4))
    for axis, uv in enumerate(faces):
        rows = np.flatnonzero(w[:, axis] > 0.0)
        if len(rows):
            rgba[rows] += w[rows, axis, None] * sample(image, uv[rows], interpolation, extension, unassociate)
    return rgba
