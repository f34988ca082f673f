"""Noise textures with Cycles' values: Perlin noise (svm/noise.h) and its fractals (fBm and the multifractal
types) behind the Noise Texture, and White Noise.

Perlin noise is the improved-noise gradient lattice hashed by lookup3 (hashes.py), with Cycles' gradient sets,
the quintic fade and the per-dimension scale factors (0.25, 0.6616, 0.982, 0.8344); coordinates wrap every 1e5
as in Cycles. The lattice and the interpolation run in float64 (Cycles: float32), so values agree to ~1e-6 away
from cell boundaries.
"""
import numpy as np

from .expr import kernel
from .hashes import U32, hash_float, hash_to_float3, hash_uint, u32


# --- Perlin noise (svm/noise.h) -------------------------------------------------------------------------------

def _fade(t):
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


def _neg(v, bit):
    return np.where(bit != 0, -v, v)


def _grad(h, d):
    """Cycles' grad1..grad4: the dot product of the hashed lattice gradient with the offset d (list of arrays)."""
    h = h.astype(np.int64)
    if len(d) == 1:
        h = h & 15
        return _neg(1.0 + (h & 7), h & 8) * d[0]
    if len(d) == 2:
        h = h & 7
        u = np.where(h < 4, d[0], d[1])
        v = 2.0 * np.where(h < 4, d[1], d[0])
        return _neg(u, h & 1) + _neg(v, h & 2)
    if len(d) == 3:
        h = h & 15
        u = np.where(h < 8, d[0], d[1])
        vt = np.where((h == 12) | (h == 14), d[0], d[2])
        v = np.where(h < 4, d[1], vt)
        return _neg(u, h & 1) + _neg(v, h & 2)
    h = h & 31
    u = np.where(h < 24, d[0], d[1])
    v = np.where(h < 16, d[1], d[2])
    s = np.where(h < 8, d[2], d[3])
    return _neg(u, h & 1) + _neg(v, h & 2) + _neg(s, h & 4)


_SCALE = {1: 0.25, 2: 0.6616, 3: 0.9820, 4: 0.8344}


def snoise(p):
    """Cycles' snoise_{1,2,3,4}d: signed Perlin noise (about [-1, 1]) at points p, a list of D float arrays."""
    p = [np.fmod(np.asarray(c, np.float64), 100000.0) for c in p]
    cell = [np.floor(c) for c in p]
    f = [c - i for c, i in zip(p, cell)]
    ci = [u32(i) for i in cell]
    fades = [_fade(x) for x in f]
    dim = len(p)
    values = {}
    with np.errstate(over='ignore'):
        for corner in range(1 << dim):
            bits = [(corner >> k) & 1 for k in range(dim)]
            h = hash_uint(*[c + U32(b) for c, b in zip(ci, bits)])
            values[corner] = _grad(h, [x - b for x, b in zip(f, bits)])
    for k in range(dim):                        # interpolate along x, then y, ...
        step = 1 << k
        values = {c: values[c] * (1.0 - fades[k]) + values[c + step] * fades[k]
                  for c in values if not c & step}
    return _SCALE[dim] * values[0]


def lerp(a, b, t):
    return (1.0 - t) * a + t * b


def _scaled(p, s):
    return [c * s for c in p]


def clamp_detail(detail):
    """Cycles' clamp(detail, 0, 15) of the Noise and Voronoi nodes, () or (N,) float64 (NaN -> 0)."""
    return np.clip(np.nan_to_num(np.asarray(detail, np.float64), nan=0.0), 0.0, 15.0)


def _octaves(detail):
    """(floor(detail), detail - floor(detail), the loop count): the octaves of the largest detail among the hits,
    plus one when some hit blends a fractional octave. ``detail`` () or (N,), already clamped by the caller."""
    detail = np.asarray(detail, np.float64)
    whole = np.floor(detail)
    rmd = detail - whole
    return whole, rmd, int(np.max(whole + (rmd != 0.0), initial=0.0)) + 1


def fbm(p, detail, roughness, lacunarity, normalize):
    """Cycles' noise_fbm per hit: sum over octaves i <= floor(detail) of roughness^i snoise(lacunarity^i p), then
    the octave floor(detail) + 1 blended by detail - floor(detail) (normalize: each sum mapped to [0, 1] by its
    amplitude sum before the blend). ``detail`` () or (N,) >= 0: the loop runs to the largest and each hit
    keeps its own octaves (masked), so a hit's value is the constant-detail value for its detail."""
    whole, rmd, count = _octaves(detail)
    fscale, amp, maxamp, total = 1.0, 1.0, 0.0, 0.0
    sum2, maxamp2 = 0.0, 1.0                  # the blended octave's sum and amplitude sum
    for i in range(count):
        t = snoise(_scaled(p, fscale)) * amp
        full, last = i <= whole, (i == whole + 1.0) & (rmd != 0.0)
        sum2 = np.where(last, total + t, sum2)
        maxamp2 = np.where(last, maxamp + amp, maxamp2)
        total = np.where(full, total + t, total)
        maxamp = np.where(full, maxamp + amp, maxamp)
        amp = amp * roughness
        fscale = fscale * lacunarity
    if normalize:
        plain = 0.5 * total / maxamp + 0.5
        return np.where(rmd != 0.0, lerp(plain, 0.5 * sum2 / maxamp2 + 0.5, rmd), plain)
    return np.where(rmd != 0.0, lerp(total, sum2, rmd), total)


def multi_fractal(p, detail, roughness, lacunarity):
    """Cycles' noise_multi_fractal: the product over octaves i <= floor(detail) of (roughness^i snoise + 1), the
    next octave's factor (rmd roughness^i snoise + 1) for a fractional detail; per hit as in fbm."""
    whole, rmd, count = _octaves(detail)
    value, pwr = 1.0, 1.0
    for i in range(count):
        s = snoise(p)
        full, last = i <= whole, (i == whole + 1.0) & (rmd != 0.0)
        value = np.where(full, value * (pwr * s + 1.0), np.where(last, value * (rmd * pwr * s + 1.0), value))
        pwr = pwr * roughness
        p = _scaled(p, lacunarity)
    return value


def hetero_terrain(p, detail, roughness, lacunarity, offset):
    """Cycles' noise_hetero_terrain: offset + snoise, then octaves 1..floor(detail) each adding
    (snoise + offset) roughness^i x the value so far, the next one scaled by the fraction; per hit as in fbm."""
    whole, rmd, count = _octaves(detail)
    pwr = roughness
    value = offset + snoise(p)
    p = _scaled(p, lacunarity)
    for i in range(1, count):
        increment = (snoise(p) + offset) * pwr * value
        full, last = i <= whole, (i == whole + 1.0) & (rmd != 0.0)
        value = np.where(full, value + increment, np.where(last, value + rmd * increment, value))
        pwr = pwr * roughness
        p = _scaled(p, lacunarity)
    return value


def hybrid_multi_fractal(p, detail, roughness, lacunarity, offset, gain):
    """Cycles' noise_hybrid_multi_fractal: octaves weighted by the previous signal (weight capped at 1), a hit's
    loop stopped once its weight falls to 0.001 or past floor(detail), the next octave scaled by the fraction."""
    whole, rmd, count = _octaves(detail)
    pwr, value = 1.0, 0.0
    weight = np.ones(np.broadcast(*p, whole).shape)
    for i in range(count):
        alive = weight > 0.001
        active = alive & (i <= whole)
        blend = alive & (i == whole + 1.0) & (rmd != 0.0)
        capped = np.minimum(weight, 1.0)
        signal = (snoise(p) + offset) * pwr
        pwr = pwr * roughness
        value = value + np.where(active, capped * signal, np.where(blend, rmd * capped * signal, 0.0))
        weight = np.where(active, capped * gain * signal, weight)
        p = _scaled(p, lacunarity)
    return value


def ridged_multi_fractal(p, detail, roughness, lacunarity, offset, gain):
    """Cycles' noise_ridged_multi_fractal: squared (offset - |snoise|) ridges, each weighted by the previous one
    (clamp(signal gain, 0, 1)), octaves 1..floor(detail) (Cycles blends no fractional octave here); per hit."""
    whole, _, _ = _octaves(detail)
    pwr = roughness
    signal = offset - np.abs(snoise(p))
    signal = signal * signal
    value = signal
    for i in range(1, int(np.max(whole, initial=0.0)) + 1):
        p = _scaled(p, lacunarity)
        weight = np.clip(signal * gain, 0.0, 1.0)
        octave = offset - np.abs(snoise(p))
        octave = octave * octave * weight
        full = i <= whole
        value = np.where(full, value + octave * pwr, value)
        signal = np.where(full, octave, signal)
        pwr = pwr * roughness
    return value


def random_offset(seed, k):
    """Cycles' random_floatN_offset component k: 100 + 100 hash(seed, k), in float32 as Cycles computes it."""
    if k is None:
        h = np.float32(hash_float(seed)[0])
    else:
        h = np.float32(hash_float(seed, float(k))[0])
    return float(np.float32(100.0) + h * np.float32(100.0))


def _offset(p, seed):
    """The point p (list of D arrays) moved by Cycles' random_float{,2,3,4}_offset(seed): 1D adds
    random_offset(seed), higher dimensions add random_offset(seed, k) to component k."""
    if len(p) == 1:
        return [p[0] + random_offset(seed, None)]
    return [c + random_offset(seed, k) for k, c in enumerate(p)]


def _points(vector, w, dimensions):
    vector = np.asarray(vector, np.float64)
    w = np.asarray(w, np.float64)
    if dimensions == '1D':
        return [w]
    comps = [vector[..., i] for i in range(3)]
    if dimensions == '2D':
        return comps[:2]
    if dimensions == '3D':
        return comps
    return [*comps, np.broadcast_to(w, comps[0].shape)]


def _noise_select(p, noise_type, detail, roughness, lacunarity, offset, gain, normalize):
    if noise_type == 'MULTIFRACTAL':
        return multi_fractal(p, detail, roughness, lacunarity)
    if noise_type == 'HYBRID_MULTIFRACTAL':
        return hybrid_multi_fractal(p, detail, roughness, lacunarity, offset, gain)
    if noise_type == 'RIDGED_MULTIFRACTAL':
        return ridged_multi_fractal(p, detail, roughness, lacunarity, offset, gain)
    if noise_type == 'HETERO_TERRAIN':
        return hetero_terrain(p, detail, roughness, lacunarity, offset)
    return fbm(p, detail, roughness, lacunarity, normalize)


@kernel("tex.noise")
def noise_texture(ctx, vector, w, scale, detail, roughness, lacunarity, offset, gain, distortion, dimensions,
                  noise_type, normalize, output):
    """Noise Texture (Cycles' svm_node_tex_noise): the fractal of Perlin noise at (vector, w) x scale, the point
    first displaced by snoise x distortion at seeded offsets; output 'fac' (N,) or 'color' (N, 3) (the value and
    two more fractals at seeded offsets). Every input may vary per hit: ``detail`` () or (N,), clamped to
    [0, 15] as Cycles clamps it (NaN -> 0, as its fmaxf), sets each hit's octave count; roughness >= 0."""
    detail = clamp_detail(detail)
    roughness = np.maximum(np.asarray(roughness, np.float64), 0.0)
    scale = np.asarray(scale, np.float64)
    p = _points(np.asarray(vector, np.float64) * np.asarray(scale)[..., None], np.asarray(w) * scale, dimensions)
    distortion = np.asarray(distortion, np.float64)
    if np.any(distortion != 0.0):          # component k displaced by snoise at the point offset by seed k
        p = [c + snoise(_offset(p, float(k))) * distortion for k, c in enumerate(p)]
    args = (noise_type, detail, roughness, lacunarity, offset, gain, normalize)
    value = _noise_select(p, *args)
    if output == 'fac':
        return value
    dim = len(p)                           # the colour's G and B: the fractal at the points of seeds D and D + 1
    channels = [value] + [_noise_select(_offset(p, float(s)), *args) for s in (dim, dim + 1)]
    return np.stack(np.broadcast_arrays(*channels), axis=-1)


# --- White Noise (svm/white_noise.h) -------------------------------------------------------------------------

@kernel("tex.white_noise")
def white_noise(ctx, vector, w, dimensions, output):
    """White Noise Texture: Cycles' hash of the float32 bits of (vector, w) per dimension count; 'value' (N,) in
    [0, 1] or 'color' (N, 3)."""
    p = _points(vector, w, dimensions)
    single = np.ndim(p[0]) == 0
    p = np.broadcast_arrays(*[np.atleast_1d(c) for c in p])
    out = hash_float(*p) if output == 'value' else hash_to_float3(*p)
    return out[0] if single else out
