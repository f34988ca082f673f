"""Camera paths per row: the sample keys (sampling/sampler.py Sampler.keys, bit for bit) and the rays of a pinhole or
orthographic camera without depth of field (camera.py generate_rays), written straight into a wave's free slots.
Depth of field and panoramas take the NumPy camera (kernels/path.py decides)."""
import math

import numpy as np

from . import sampler as ks
from . import vec3
from .jit import kernel

_M32 = 0xFFFFFFFF


@kernel
def keys(seed, pixel, sample, batches):
    """Sampler.keys for one path: (pixel_key, index, path_key), integers < 2^32.

    pixel_key hashes (seed, pixel, the index's high word[, batch]); index = sample // batches (low 32 bits);
    path_key = rng.path_keys(seed, pixel, sample)."""
    m = np.uint64(_M32)
    s = np.uint64(sample)
    b = np.uint64(batches)
    index = s // b
    p = np.uint64(pixel) & m
    seed32 = np.uint64(seed) & m
    pixel_key = ks.pcg(ks.pcg(seed32 ^ np.uint64(0x2545F491)) ^ p) ^ ks.pcg(index >> np.uint64(32))
    if batches > 1:
        pixel_key = ks.pcg(pixel_key ^ ks.pcg(((s % b) + np.uint64(0x51ED27)) & m))
    k = ks.pcg(seed32)
    k = ks.pcg(k ^ p)
    k = ks.pcg(k ^ (s >> np.uint64(32)))
    path_key = ks.pcg(k ^ (s & m))
    return pixel_key, index & m, path_key


@kernel
def fill(cam, seed, batches, stratified_dims, pixel, sample, a, b, slots, start, L):
    """Camera paths for rows [a, b) into slots[start:]: keys, film jitter (dimensions 0, 1), the ray and a path's
    initial state; returns the slots written. A non-finite ray poisons its sample (L = NaN) and takes no slot.

    cam: (x0, x1, y0, y1, width, height, clip_start, clip_end, orthographic, m (3 x 3 rotation rows), eye - origin)
    as camera.generate_rays reads it; rays in the accelerator frame, float32."""
    x0, x1, y0, y1, width, height, clip_start, clip_end, ortho, r0, r1, r2, eye = cam
    j = start
    for row in range(a, b):
        pixel_key, index, path_key = keys(seed, pixel[row], sample[row], batches)
        u0, u1 = ks.get2d(pixel_key, index, path_key, stratified_dims, 0)
        col = np.float64(pixel[row] % width) + u0
        line = np.float64(pixel[row] // width) + u1
        x = x0 + (x1 - x0) * (col / width)
        y = y1 - (y1 - y0) * (line / height)
        if ortho:
            start_p = vec3.add((vec3.dot((x, y, 0.0), r0), vec3.dot((x, y, 0.0), r1), vec3.dot((x, y, 0.0), r2)), eye)
            d = vec3.normalize((-r0[2], -r1[2], -r2[2]))
            o = vec3.add(start_p, vec3.scale(d, clip_start))
            t_max = min(clip_end - clip_start, 3.0e38)
        else:
            local = (x, y, -1.0)
            cos_axis = 1.0 / math.sqrt(vec3.dot(local, local))
            d = vec3.normalize(vec3.scale((vec3.dot(local, r0), vec3.dot(local, r1), vec3.dot(local, r2)), cos_axis))
            t_min = clip_start / cos_axis
            t_max = min(clip_end / cos_axis - t_min, 3.0e38)
            o = vec3.add(eye, vec3.scale(d, t_min))
        o32 = (np.float32(o[0]), np.float32(o[1]), np.float32(o[2]))
        d32 = (np.float32(d[0]), np.float32(d[1]), np.float32(d[2]))
        if not (math.isfinite(o32[0]) and math.isfinite(o32[1]) and math.isfinite(o32[2]) and
                math.isfinite(d32[0]) and math.isfinite(d32[1]) and math.isfinite(d32[2])):
            L[row, 0] = np.nan
            continue
        slots.row[j] = row
        slots.depth[j] = 0
        slots.o[j, 0], slots.o[j, 1], slots.o[j, 2] = o32
        slots.d[j, 0], slots.d[j, 1], slots.d[j, 2] = d32
        slots.t_max[j] = np.float32(t_max)
        slots.beta[j, 0], slots.beta[j, 1], slots.beta[j, 2] = 1.0, 1.0, 1.0
        slots.pdf_prev[j] = 0.0
        slots.delta_prev[j] = True
        slots.final[j] = False
        slots.mis_t[j] = 0.0
        slots.eta_scale[j] = 1.0
        slots.pixel_key[j], slots.index[j], slots.path_key[j] = pixel_key, index, path_key
        j += 1
    return j - start


def camera_tuple(camera, origin):
    """The pinhole or orthographic camera as ``fill`` reads it, or None for one it does not model (depth of
    field, panoramas: the NumPy camera)."""
    if camera.panorama or camera.has_dof:
        return None
    m = np.asarray(camera.world_from_camera, np.float64)
    x0, x1, y0, y1 = (float(v) for v in camera.frame)
    rows = tuple(tuple(float(v) for v in m[k, :3]) for k in range(3))
    eye = tuple(float(v) for v in m[:3, 3] - np.asarray(origin, np.float64))
    return (x0, x1, y0, y1, int(camera.width), int(camera.height), float(camera.clip_start), float(camera.clip_end),
            bool(camera.orthographic), rows[0], rows[1], rows[2], eye)
