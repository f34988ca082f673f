"""Pattern textures with Cycles' values: Checker, Gradient, Wave, Magic and Brick (svm/checker.h, gradient.h,
wave.h, magic.h, brick.h), closed-form functions of the coordinate (Wave adds fBm distortion from noise.py).
"""
import numpy as np

from .expr import kernel
from .hashes import U32, u32
from .noise import clamp_detail, fbm


# --- Checker, Gradient (svm/checker.h, svm/gradient.h) -----------------------------------------------------------

@kernel("tex.checker")
def checker(ctx, vector, color1, color2, scale, output):
    """Checker Texture (Cycles' svm_checker): parity of floor((p scale + 1e-6) 0.999999) summed over x, y, z; Fac 1
    (Color 1) where (x even == y even) == z odd, else 0 (Color 2)."""
    p = np.asarray(vector, np.float64) * np.asarray(scale, np.float64)[..., None]
    i = np.abs(np.floor((p + 1e-6) * 0.999999)).astype(np.int64) % 2
    fac = np.where((i[..., 0] == i[..., 1]) == (i[..., 2] == 1), 1.0, 0.0)
    if output == 'fac':
        return fac
    return np.where(fac[..., None] == 1.0, np.asarray(color1, np.float64), np.asarray(color2, np.float64))


@kernel("tex.gradient")
def gradient(ctx, vector, gradient_type):
    """Gradient Texture (Cycles' svm_gradient) of (x, y, z), clamped to [0, 1]: Linear x, Quadratic max(x, 0)^2,
    Easing smoothstep, Diagonal (x + y) / 2, Radial atan2(y, x) / 2pi + 1/2, (Quadratic) Sphere
    max(0.999999 - |p|, 0) (squared)."""
    v = np.asarray(vector, np.float64)
    x, y = v[..., 0], v[..., 1]
    if gradient_type == 'QUADRATIC':
        r = np.maximum(x, 0.0)
        f = r * r
    elif gradient_type == 'EASING':
        r = np.clip(x, 0.0, 1.0)
        t = r * r
        f = 3.0 * t - 2.0 * t * r
    elif gradient_type == 'DIAGONAL':
        f = (x + y) * 0.5
    elif gradient_type == 'RADIAL':
        f = np.arctan2(y, x) / (2.0 * np.pi) + 0.5
    elif gradient_type in ('QUADRATIC_SPHERE', 'SPHERICAL'):
        r = np.maximum(0.999999 - np.linalg.norm(v, axis=-1), 0.0)
        f = r * r if gradient_type == 'QUADRATIC_SPHERE' else r
    else:
        f = x
    return np.clip(f, 0.0, 1.0)


# --- Wave, Magic (svm/wave.h, svm/magic.h) ----------------------------------------------------------------------

@kernel("tex.wave")
def wave(ctx, vector, scale, detail, distortion, detail_scale, detail_roughness, phase, wave_type, direction,
         profile):
    """Wave Texture (Cycles' svm_wave) at p = (vector scale + 1e-6) 0.999999: n = 20 x (Bands) the coordinate
    along the direction (Diagonal: 10 (x + y + z)) or (Rings) the distance from the axis (Spherical: the origin),
    plus phase and distortion x (2 fBm(p detail_scale) - 1) (normalized fBm, lacunarity 2); Sine
    0.5 + 0.5 sin(n - pi/2), Saw frac(n / 2pi), Triangle 2 |n/2pi - round(n/2pi)|. Every float input may vary
    per hit, () or (N,); ``detail`` sets each hit's fBm octaves. Cycles' svm_wave passes detail to noise_fbm
    unclamped; here it is clamped to [0, 15] (the socket's range) so the octave loop stays bounded: a linked
    detail beyond 15 differs from Cycles by the octaves past the 16th, and a negative one reads as 0 (Cycles
    truncates it toward 0 and blends by detail - floor(detail); at detail <= -1 its sum is 0/0)."""
    p = np.asarray(vector, np.float64) * np.asarray(scale, np.float64)[..., None]
    p = (p + 1e-6) * 0.999999
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    if wave_type == 'BANDS':
        n = {'X': x * 20.0, 'Y': y * 20.0, 'Z': z * 20.0}.get(direction, (x + y + z) * 10.0)
    else:
        keep = {'X': (0.0, 1.0, 1.0), 'Y': (1.0, 0.0, 1.0), 'Z': (1.0, 1.0, 0.0)}.get(direction, (1.0, 1.0, 1.0))
        n = np.linalg.norm(p * np.asarray(keep), axis=-1) * 20.0
    n = n + phase
    distortion = np.asarray(distortion, np.float64)
    if np.any(distortion != 0.0):
        q = p * np.asarray(detail_scale, np.float64)[..., None]
        f = fbm([q[..., 0], q[..., 1], q[..., 2]], clamp_detail(detail),
                np.asarray(detail_roughness, np.float64), 2.0, True)
        n = n + distortion * (f * 2.0 - 1.0)
    if profile == 'SIN':
        return 0.5 + 0.5 * np.sin(n - 0.5 * np.pi)
    n = n / (2.0 * np.pi)
    if profile == 'SAW':
        return n - np.floor(n)
    return np.abs(n - np.floor(n + 0.5)) * 2.0


_MAGIC_STEPS = (                       # the turbulence chain of Cycles' svm_magic: (channel set, its new value)
    (1, lambda x, y, z: -np.cos(x - y + z)), (0, lambda x, y, z: np.cos(x - y - z)),
    (2, lambda x, y, z: np.sin(-x - y - z)), (0, lambda x, y, z: -np.cos(-x + y - z)),
    (1, lambda x, y, z: -np.sin(-x + y + z)), (1, lambda x, y, z: -np.cos(-x + y + z)),
    (0, lambda x, y, z: np.cos(x + y + z)), (2, lambda x, y, z: np.sin(x + y - z)),
    (0, lambda x, y, z: -np.cos(-x - y + z)), (1, lambda x, y, z: -np.sin(x - y + z)),
)


@kernel("tex.magic")
def magic(ctx, vector, scale, distortion, depth, output):
    """Magic Texture (Cycles' svm_magic): sines of 5 scale (±x ± y ± z) (coordinates wrapped by fmod 2pi first),
    then ``depth`` steps of the turbulence chain, each scaled by distortion; colour 0.5 - c / (2 distortion)
    (0.5 - c when distortion is 0), Fac its channel mean."""
    v = np.fmod(np.asarray(vector, np.float64), 2.0 * np.pi)
    s = 5.0 * np.asarray(scale, np.float64)
    px, py, pz = v[..., 0], v[..., 1], v[..., 2]
    c = [np.sin((px + py + pz) * s), np.cos((-px + py - pz) * s), -np.cos((-px - py + pz) * s)]
    d = np.asarray(distortion, np.float64)
    if depth > 0:
        c = [k * d for k in c]
        for channel, step in _MAGIC_STEPS[:min(int(depth), 10)]:
            c[channel] = step(*c) * d
    safe = np.where(d != 0.0, 2.0 * d, 1.0)
    color = np.stack(np.broadcast_arrays(*[0.5 - k / safe for k in c]), axis=-1)
    return color.mean(axis=-1) if output == 'fac' else color


# --- Brick (svm/brick.h) ------------------------------------------------------------------------------------------

def brick_noise(n):
    """Cycles' brick_noise: an integer hash of uint32 n -> [0, 1) (uint32 wrapping arithmetic)."""
    with np.errstate(over='ignore'):
        n = (u32(n) + U32(1013)) & U32(0x7fffffff)
        n = (n >> U32(13)) ^ n
        nn = (n * (n * n * U32(60493) + U32(19990303)) + U32(1376312589)) & U32(0x7fffffff)
    return 0.5 * (nn.astype(np.float32) / np.float32(1073741824.0)).astype(np.float64)


def _smoothstep(f):
    f = np.clip(f, 0.0, 1.0)
    return 3.0 * f * f - 2.0 * f * f * f


@kernel("tex.brick")
def brick(ctx, vector, color1, color2, mortar, scale, mortar_size, mortar_smooth, bias, brick_width, row_height,
          offset_amount, offset_frequency, squash_amount, squash_frequency, output):
    """Brick Texture (Cycles' svm_brick) at p = vector scale: rows of height row_height, every offset_frequency-th
    row shifted by offset_amount x brick width and every squash_frequency-th row's bricks squash_amount wide;
    each brick tinted between Color 1 and Color 2 by clamp(brick_noise(row << 16 + brick) + bias); Fac (the
    mortar weight) 1 within mortar_size of a brick edge, smoothed by mortar_smooth."""
    p = np.asarray(vector, np.float64) * np.asarray(scale, np.float64)[..., None]
    x, y = p[..., 0], p[..., 1]
    row_height = np.asarray(row_height, np.float64)
    rownum = np.floor(y / row_height).astype(np.int64)
    width = np.broadcast_to(np.asarray(brick_width, np.float64), rownum.shape)
    offset = np.zeros(rownum.shape)
    if offset_frequency and squash_frequency:
        width = np.where(np.remainder(rownum, squash_frequency) != 0, width, width * squash_amount)
        offset = np.where(np.remainder(rownum, offset_frequency) != 0, 0.0, width * offset_amount)
    bricknum = np.floor((x + offset) / width).astype(np.int64)
    bx = (x + offset) - width * bricknum
    by = y - row_height * rownum
    tint = np.clip(brick_noise((rownum << 16) + (bricknum & 0xFFFF)) + bias, 0.0, 1.0)
    min_dist = np.minimum(np.minimum(bx, by), np.minimum(width - bx, row_height - by))
    mortar_size = np.asarray(mortar_size, np.float64)
    mortar_smooth = np.asarray(mortar_smooth, np.float64)
    safe_size = np.where(mortar_size != 0.0, mortar_size, 1.0)
    safe_smooth = np.where(mortar_smooth != 0.0, mortar_smooth, 1.0)
    smooth = _smoothstep((1.0 - min_dist / safe_size) / safe_smooth)
    f = np.where(min_dist >= mortar_size, 0.0, np.where(mortar_smooth == 0.0, 1.0, smooth))
    if output == 'fac':
        return f
    t = tint[..., None]
    c1 = np.where((f != 1.0)[..., None], (1.0 - t) * np.asarray(color1) + t * np.asarray(color2),
                  np.asarray(color1, np.float64))
    return c1 * (1.0 - f[..., None]) + np.asarray(mortar, np.float64) * f[..., None]
