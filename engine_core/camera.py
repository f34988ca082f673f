"""Primary rays: the pinhole camera and the box pixel filter.

Pixel (i, j) covers [i, i+1) x [j, j+1) in raster space, j = 0 at the top row. A box filter of width one pixel
means each sample lands uniformly in its own pixel and the pixel value is the plain mean of its samples.
"""
import numpy as np

from .vec import dot, normalize


def generate_rays(camera, pixel, u_film, origin):
    """Rays through film positions; returns (o, d, t_max).

    pixel: (N,) int pixel index (row-major from the top-left); u_film: (N, 2) uniform jitter inside the pixel;
    origin: (3,) world position of the accelerator's rebased frame. o, d: (N, 3) float32, d of unit length;
    t_max: (N,) float32. Blender measures clip_start/clip_end along the view axis; since Embree's tnear is fixed at
    0 the origin is moved to the near plane and t_max shortened to end at the far plane.
    """
    x0, x1, y0, y1 = camera.frame
    col = (pixel % camera.width).astype(np.float64) + u_film[:, 0]
    row = (pixel // camera.width).astype(np.float64) + u_film[:, 1]
    x = x0 + (x1 - x0) * (col / camera.width)
    y = y1 - (y1 - y0) * (row / camera.height)
    m = np.asarray(camera.world_from_camera, np.float64)
    if camera.orthographic:
        start = np.stack([x, y, np.zeros_like(x)], axis=-1) @ m[:3, :3].T + (m[:3, 3] - np.asarray(origin))
        d = np.broadcast_to(normalize(-m[:3, 2][None, :]), start.shape)
        t_max = np.full(len(x), min(camera.clip_end - camera.clip_start, 3.0e38))
        o = start + d * camera.clip_start
        return o.astype(np.float32), np.ascontiguousarray(d, np.float32), t_max.astype(np.float32)
    local = np.stack([x, y, -np.ones_like(x)], axis=-1)
    cos_axis = 1.0 / np.sqrt(dot(local, local))            # cosine between the ray and the view axis
    d = (local @ m[:3, :3].T) * cos_axis[:, None]
    d = normalize(d)
    t_min = camera.clip_start / cos_axis
    t_max = np.minimum(camera.clip_end / cos_axis - t_min, 3.0e38)
    o = (m[:3, 3] - np.asarray(origin, np.float64)) + d * t_min[:, None]
    return o.astype(np.float32), d.astype(np.float32), t_max.astype(np.float32)


def film_jitter(sampler, keys):
    """Dimensions 0 and 1 of every path: the position inside the pixel (box filter)."""
    return sampler.get2d(keys, 0)
