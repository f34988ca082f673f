"""Image texture kernels: images sampled as Cycles samples them.

Image texture (Cycles' svm_image_texture): texel centres at ((i + 1/2) / W, (j + 1/2) / H), row 0 at v = 0
(Blender's pixel order, bottom to top). The stored texels are interpolated first (Closest: the texel under the
point; Linear: bilinear; Cubic: the uniform cubic B-spline over 4 x 4 texels, as Cycles' cubic is), then the
colour is un-premultiplied where the Alpha output is used, then an 8-bit sRGB image (kept in sRGB, as Cycles keeps
it) is decoded to linear. Extension: Repeat wraps, Extend clamps to the edge texel, Clip reads transparent black
texels outside the image (so a filtered lookup fades out over half a texel past the edge, as Cycles'), Mirror reflects. A missing image reads magenta (1, 0, 1, 1), as in Cycles.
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


@kernel("tex.image")
def image_texture(ctx, vector, image, interpolation, extension, unassociate):
    """Image Texture (flat projection): RGBA (N, 4) in scene-linear, Cycles' order of operations (module doc)."""
    vector = np.asarray(vector, np.float64)
    single = vector.ndim == 1
    uv = vector.reshape(-1, 3)[:, :2]
    if image is None:
        rgba = np.broadcast_to(MISSING_RGBA, (len(uv), 4)).copy()
    else:
        rgba = lookup(image, uv, interpolation, extension)
        if unassociate and not image.is_data:
            a = rgba[:, 3]
            partial = (a != 1.0) & (a != 0.0)
            if partial.any():
                rgba[partial, :3] /= a[partial, None]
        if image.srgb:
            rgba[:, :3] = srgb_to_linear(rgba[:, :3])
    return rgba[0] if single else rgba
