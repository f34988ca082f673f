"""Procedural texture kernels with Cycles' values: Checker, Gradient, White Noise, Noise (Perlin fBm and the
multifractal types), Voronoi (F1/F2, fractal octaves).

Cycles' hashes are Bob Jenkins' lookup3 ``final``/``mix`` on uint32 words (util/hash.h), reproduced bit for bit
with uint32 NumPy arithmetic: a float is hashed by its float32 bit pattern, a hash becomes a float in [0, 1] as
float32(h) * 2^-32. Perlin noise (svm/noise.h) is the improved-noise gradient lattice with Cycles' gradient sets,
the quintic fade and the per-dimension scale factors (0.25, 0.6616, 0.982, 0.8344); coordinates wrap every 1e5
as in Cycles. The lattice and the interpolation run in float64 (Cycles: float32), so values agree to ~1e-6 away
from cell boundaries; only hash inputs that are themselves floats (White Noise, Voronoi cells) go through float32.
"""
import numpy as np

from .expr import kernel

_U32 = np.uint32


def _u32(x):
    """Integers (any signed type) -> their uint32 two's-complement words."""
    return (np.asarray(x).astype(np.int64) & 0xFFFFFFFF).astype(_U32)


def _rot(x, k):
    return (x << _U32(k)) | (x >> _U32(32 - k))


def _final(a, b, c):
    c = (c ^ b) - _rot(b, 14)
    a = (a ^ c) - _rot(c, 11)
    b = (b ^ a) - _rot(a, 25)
    c = (c ^ b) - _rot(b, 16)
    a = (a ^ c) - _rot(c, 4)
    b = (b ^ a) - _rot(a, 14)
    c = (c ^ b) - _rot(b, 24)
    return c


def _mix(a, b, c):
    a = (a - c) ^ _rot(c, 4)
    c = c + b
    b = (b - a) ^ _rot(a, 6)
    a = a + c
    c = (c - b) ^ _rot(b, 8)
    b = b + a
    a = (a - c) ^ _rot(c, 16)
    c = c + b
    b = (b - a) ^ _rot(a, 19)
    a = a + c
    c = (c - b) ^ _rot(b, 4)
    b = b + a
    return a, b, c


def hash_uint(*keys):
    """Cycles' hash_uint / hash_uint2 / hash_uint3 / hash_uint4 of 1-4 uint32 arrays (broadcast): uint32 array."""
    keys = np.broadcast_arrays(*[np.atleast_1d(np.asarray(k, _U32)) for k in keys])
    n = len(keys)
    with np.errstate(over='ignore'):
        init = np.full(keys[0].shape, (0xdeadbeef + (n << 2) + 13) & 0xFFFFFFFF, _U32)
        a, b, c = init.copy(), init.copy(), init.copy()
        if n == 4:
            a, b, c = _mix(a + keys[0], b + keys[1], c + keys[2])
            return _final(a + keys[3], b, c)
        a = a + keys[0]
        if n >= 2:
            b = b + keys[1]
        if n == 3:
            c = c + keys[2]
        return _final(a, b, c)


def uint_to_float(h):
    """Cycles' uint_to_float_incl: float32(h) * 2^-32 (the float32 of 0xFFFFFFFF is 2^32), in [0, 1]."""
    return (np.asarray(h).astype(np.float32) * np.float32(2.0 ** -32)).astype(np.float64)


def float_bits(x):
    return np.ascontiguousarray(np.asarray(x, np.float32)).view(_U32)


def hash_float(*xs):
    """Cycles' hash_float{,2,3,4}_to_float: the float32 bit patterns of 1-4 floats hashed to [0, 1] (float64)."""
    return uint_to_float(hash_uint(*[float_bits(np.atleast_1d(x)) for x in xs]))


def hash_to_float3(*xs):
    """Cycles' hash_float{,2,3,4}_to_float3 (and hash_float3_to_float3): three hashes of the components, the
    later ones salted as Cycles salts them. (N, 3)."""
    xs = [np.asarray(x, np.float64) for x in xs]
    if len(xs) in (1, 2, 3):
        return np.stack([hash_float(*xs), hash_float(*xs, 1.0), hash_float(*xs, 2.0)], axis=-1)
    x, y, z, w = xs
    return np.stack([hash_float(x, y, z, w), hash_float(z, x, w, y), hash_float(w, z, y, x)], axis=-1)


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
    ci = [_u32(i) for i in cell]
    fades = [_fade(x) for x in f]
    dim = len(p)
    values = {}
    with np.errstate(over='ignore'):
        for corner in range(1 << dim):
            bits = [(corner >> k) & 1 for k in range(dim)]
            h = hash_uint(*[c + _U32(b) for c, b in zip(ci, bits)])
            values[corner] = _grad(h, [x - b for x, b in zip(f, bits)])
    for k in range(dim):                        # interpolate along x, then y, ...
        step = 1 << k
        values = {c: values[c] * (1.0 - fades[k]) + values[c + step] * fades[k]
                  for c in values if not c & step}
    return _SCALE[dim] * values[0]


def _lerp(a, b, t):
    return (1.0 - t) * a + t * b


def _scaled(p, s):
    return [c * s for c in p]


def fbm(p, detail, roughness, lacunarity, normalize):
    """Cycles' noise_fbm: sum over octaves i <= int(detail) of amp^i snoise(lacunarity^i p), the fractional
    octave blended by detail - floor(detail); normalize maps to [0, 1] by the amplitude sum."""
    fscale, amp, maxamp, total = 1.0, 1.0, 0.0, 0.0
    for _ in range(int(detail) + 1):
        total = total + snoise(_scaled(p, fscale)) * amp
        maxamp = maxamp + amp
        amp = amp * roughness
        fscale = fscale * lacunarity
    rmd = detail - np.floor(detail)
    if rmd != 0.0:
        sum2 = total + snoise(_scaled(p, fscale)) * amp
        if normalize:
            return _lerp(0.5 * total / maxamp + 0.5, 0.5 * sum2 / (maxamp + amp) + 0.5, rmd)
        return _lerp(total, sum2, rmd)
    return 0.5 * total / maxamp + 0.5 if normalize else total


def multi_fractal(p, detail, roughness, lacunarity):
    """Cycles' noise_multi_fractal: the product of (amp^i snoise + 1) over the octaves."""
    value, pwr = 1.0, 1.0
    for _ in range(int(detail) + 1):
        value = value * (pwr * snoise(p) + 1.0)
        pwr = pwr * roughness
        p = _scaled(p, lacunarity)
    rmd = detail - np.floor(detail)
    if rmd != 0.0:
        value = value * (rmd * pwr * snoise(p) + 1.0)
    return value


def hetero_terrain(p, detail, roughness, lacunarity, offset):
    """Cycles' noise_hetero_terrain: octaves scaled by the value so far (offset + snoise first)."""
    pwr = roughness
    value = offset + snoise(p)
    p = _scaled(p, lacunarity)
    for _ in range(1, int(detail) + 1):
        value = value + (snoise(p) + offset) * pwr * value
        pwr = pwr * roughness
        p = _scaled(p, lacunarity)
    rmd = detail - np.floor(detail)
    if rmd != 0.0:
        value = value + rmd * ((snoise(p) + offset) * pwr * value)
    return value


def hybrid_multi_fractal(p, detail, roughness, lacunarity, offset, gain):
    """Cycles' noise_hybrid_multi_fractal: octaves weighted by the previous signal (per hit, stopped once the
    weight falls to 0.001, as Cycles' loop stops)."""
    pwr, value = 1.0, 0.0
    weight = np.ones(np.broadcast(*p).shape)
    for _ in range(int(detail) + 1):
        active = weight > 0.001
        weight = np.where(active, np.minimum(weight, 1.0), weight)
        signal = (snoise(p) + offset) * pwr
        pwr = pwr * roughness
        value = value + np.where(active, weight * signal, 0.0)
        weight = np.where(active, weight * gain * signal, weight)
        p = _scaled(p, lacunarity)
    rmd = detail - np.floor(detail)
    if rmd != 0.0:
        active = weight > 0.001
        signal = (snoise(p) + offset) * pwr
        value = value + np.where(active, rmd * np.minimum(weight, 1.0) * signal, 0.0)
    return value


def ridged_multi_fractal(p, detail, roughness, lacunarity, offset, gain):
    """Cycles' noise_ridged_multi_fractal: squared (offset - |snoise|) ridges, weighted by the previous one."""
    pwr = roughness
    signal = offset - np.abs(snoise(p))
    signal = signal * signal
    value = signal
    for _ in range(1, int(detail) + 1):
        p = _scaled(p, lacunarity)
        weight = np.clip(signal * gain, 0.0, 1.0)
        signal = offset - np.abs(snoise(p))
        signal = signal * signal * weight
        value = value + signal * pwr
        pwr = pwr * roughness
    return value


def random_offset(seed, k):
    """Cycles' random_floatN_offset component k: 100 + 100 hash(seed, k), in float32 as Cycles computes it."""
    if k is None:
        h = np.float32(hash_float(seed)[0])
    else:
        h = np.float32(hash_float(seed, float(k))[0])
    return float(np.float32(100.0) + h * np.float32(100.0))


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
def noise_texture(ctx, vector, w, scale, roughness, lacunarity, offset, gain, distortion, dimensions, noise_type,
                  detail, normalize, output):
    """Noise Texture (Cycles' svm_node_tex_noise): the fractal of Perlin noise at (vector, w) x scale, the point
    first displaced by snoise x distortion at seeded offsets; output 'fac' (N,) or 'color' (N, 3) (the value and
    two more fractals at seeded offsets). ``detail`` is constant, clamped to [0, 15]; roughness >= 0."""
    detail = float(np.clip(detail, 0.0, 15.0))
    roughness = np.maximum(np.asarray(roughness, np.float64), 0.0)
    scale = np.asarray(scale, np.float64)
    p = _points(np.asarray(vector, np.float64) * np.asarray(scale)[..., None], np.asarray(w) * scale, dimensions)
    dim = len(p)
    seeds = {1: (None,), 2: (0, 1), 3: (0, 1, 2), 4: (0, 1, 2, 3)}[dim]
    distortion = np.asarray(distortion, np.float64)
    if np.any(distortion != 0.0):
        if dim == 1:
            p = [p[0] + snoise([p[0] + random_offset(0.0, None)]) * distortion]
        else:
            p = [c + snoise([q + random_offset(float(s), k) for k, q in enumerate(p)]) * distortion
                 for c, s in zip(p, seeds)]
    args = (noise_type, detail, roughness, lacunarity, offset, gain, normalize)
    value = _noise_select(p, *args)
    if output == 'fac':
        return value
    first = {1: 1, 2: 2, 3: 3, 4: 4}[dim]
    channels = [value]
    for s in (first, first + 1):
        if dim == 1:
            q = [p[0] + random_offset(float(s), None)]
        else:
            q = [c + random_offset(float(s), k) for k, c in enumerate(p)]
        channels.append(_noise_select(q, *args))
    return np.stack(np.broadcast_arrays(*channels), axis=-1)


# --- White Noise, Checker, Gradient ------------------------------------------------------------------------------

@kernel("tex.white_noise")
def white_noise(ctx, vector, w, dimensions, output):
    """White Noise Texture: Cycles' hash of the float32 bits of (vector, w) per dimension count; 'value' (N,) in
    [0, 1] or 'color' (N, 3)."""
    p = _points(vector, w, dimensions)
    single = np.ndim(p[0]) == 0
    p = np.broadcast_arrays(*[np.atleast_1d(c) for c in p])
    out = hash_float(*p) if output == 'value' else hash_to_float3(*p)
    return out[0] if single else out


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



# --- Voronoi (svm/voronoi.h) -------------------------------------------------------------------------------------

def _distance(d, metric, exponent):
    """Cycles' voronoi_distance of offset components d (list of arrays)."""
    if metric == 'MANHATTAN':
        return sum(np.abs(c) for c in d)
    if metric == 'CHEBYCHEV':
        return np.maximum.reduce([np.abs(c) for c in d])
    if metric == 'MINKOWSKI':
        return sum(np.abs(c) ** exponent for c in d) ** (1.0 / exponent)
    return np.sqrt(sum(c * c for c in d))


def pcg_hash(v):
    """Cycles' hash_pcg{2,3}d_i (Jarzynski & Olano's PCG, in signed 32-bit integers as Cycles writes it, so the
    shift by 16 is arithmetic): a list of int32 arrays -> the hashed words, masked to 31 bits."""
    m = np.int32(1664525)
    with np.errstate(over='ignore'):
        v = [np.asarray(c, np.int64).astype(np.int32) * m + np.int32(1013904223) for c in v]
        for _ in range(2):
            if len(v) == 2:
                v[0] = v[0] + v[1] * m
                v[1] = v[1] + v[0] * m
            else:
                x, y, z = v
                x = x + y * z
                y = y + z * x
                z = z + x * y
                v = [x, y, z]
            if _ == 0:
                v = [c ^ (c >> np.int32(16)) for c in v]
    return [c & np.int32(0x7FFFFFFF) for c in v]


def hash_int_to_float(v):
    """Cycles' hash_int{2,3}_to_float{2,3}: PCG words as float32 / float32(0x7FFFFFFF) (= 2^-31), in [0, 1]."""
    return [(c.astype(np.float32) * np.float32(2.0 ** -31)).astype(np.float64) for c in pcg_hash(v)]


def _cell_hash(c, cell_hash):
    """The feature point offsets of integer cells c (list of int arrays): Cycles' PCG hash_int{2,3}_to_float{2,3}
    ('pcg', newer Blender), or the lookup3 hash_float{2,3}_to_float{2,3} of the cells as floats ('lookup3')."""
    if cell_hash == 'pcg':
        return hash_int_to_float(c)
    f = [x.astype(np.float64) for x in c]
    return [hash_float(*f), hash_float(*f, 1.0)] + ([hash_float(*f, 2.0)] if len(f) == 3 else [])


def _color3(target, cell_hash):
    """The cell colour: hash_int2_to_float3 (PCG 3D of (x, y, 0)) / hash_int3_to_float3, or lookup3's
    hash_float{2,3}_to_float3."""
    if cell_hash != 'pcg':
        f = [x.astype(np.float64) for x in target]
        return [hash_float(*f), hash_float(*f, 1.0), hash_float(*f, 2.0)]
    if len(target) == 2:
        target = [*target, np.zeros_like(target[0])]
    return hash_int_to_float(target)


def voronoi_f(p, feature, metric, exponent, randomness, cell_hash='pcg'):
    """Cycles' voronoi_f1 / voronoi_f2 over the 3^D neighbourhood: (distance, colour (N, 3), position list) of
    the nearest (F1) or second nearest (F2) feature point; ties keep the first in Cycles' loop order."""
    cell = [np.floor(c) for c in p]
    icell = [c.astype(np.int64) for c in cell]
    local = [c - i for c, i in zip(p, cell)]
    shape = np.broadcast(*p).shape
    big = np.full(shape, 8.0)
    d1, d2 = big.copy(), big.copy()
    o1 = [np.zeros(shape) for _ in p]
    o2 = [np.zeros(shape) for _ in p]
    pos1 = [np.zeros(shape) for _ in p]
    pos2 = [np.zeros(shape) for _ in p]
    dim = len(p)
    for idx in np.ndindex(*(3,) * dim):      # the last axis (x) varies fastest, as Cycles' innermost loop
        offset = [float(idx[dim - 1 - k] - 1) for k in range(dim)]
        h = _cell_hash([c + int(o) for c, o in zip(icell, offset)], cell_hash)
        point = [o + hk * randomness for o, hk in zip(offset, h)]
        d = _distance([q - l for q, l in zip(point, local)], metric, exponent)
        if feature == 'F2':
            closer = d < d1
            second = ~closer & (d < d2)
            d2 = np.where(closer, d1, np.where(second, d, d2))
            o2 = [np.where(closer, a, np.where(second, o, b)) for a, b, o in zip(o1, o2, offset)]
            pos2 = [np.where(closer, a, np.where(second, q, b)) for a, b, q in zip(pos1, pos2, point)]
        else:
            closer = d < d1
        d1 = np.where(closer, d, d1)
        o1 = [np.where(closer, o, a) for a, o in zip(o1, offset)]
        pos1 = [np.where(closer, q, a) for a, q in zip(pos1, point)]
    dist, off, pos = (d2, o2, pos2) if feature == 'F2' else (d1, o1, pos1)
    target = [c + o.astype(np.int64) for c, o in zip(icell, off)]
    color = np.stack(_color3(target, cell_hash), axis=-1)
    return dist, color, [q + c for q, c in zip(pos, cell)]


@kernel("tex.voronoi")
def voronoi_texture(ctx, vector, scale, roughness, lacunarity, exponent, randomness, dimensions, feature, metric,
                    detail, normalize, output, cell_hash='pcg'):
    """Voronoi Texture (Cycles' svm_node_tex_voronoi, F1/F2, 2D/3D): the fractal sum over octaves of the feature
    point's distance / cell colour, its position mixed per octave by amplitude and divided by scale; normalize
    divides by the amplitude sum and the largest possible distance. ``detail`` constant, clamped to [0, 15].
    ``cell_hash``: 'pcg' (Cycles of Blender 5.0+ hashes integer cells by PCG) or 'lookup3' (earlier Cycles)."""
    detail = float(np.clip(detail, 0.0, 15.0))
    roughness = float(np.clip(roughness, 0.0, 1.0))
    randomness = np.clip(np.asarray(randomness, np.float64), 0.0, 1.0)
    scale = np.asarray(scale, np.float64)
    v = np.asarray(vector, np.float64) * scale[..., None]
    dim = 2 if dimensions == '2D' else 3
    coord = [v[..., k] for k in range(dim)]
    zero_input = detail == 0.0 or roughness == 0.0 or lacunarity == 0.0
    amplitude, max_amplitude, octave_scale = 1.0, 0.0, 1.0
    dist, color, pos = 0.0, 0.0, [0.0] * dim
    for i in range(int(np.ceil(detail)) + 1):
        od, oc, op = voronoi_f([c * octave_scale for c in coord], feature, metric, exponent, randomness,
                               cell_hash)
        if zero_input:
            max_amplitude, dist, color, pos = 1.0, od, oc, op
            break
        if i <= detail:
            max_amplitude += amplitude
            dist = dist + od * amplitude
            color = color + oc * amplitude
            pos = [_lerp(a, b / octave_scale, amplitude) for a, b in zip(pos, op)]
            octave_scale *= lacunarity
            amplitude *= roughness
        else:
            rmd = detail - np.floor(detail)
            if rmd != 0.0:
                max_amplitude = _lerp(max_amplitude, max_amplitude + amplitude, rmd)
                dist = _lerp(dist, dist + od * amplitude, rmd)
                color = _lerp(color, color + oc * amplitude, rmd)
                pos = [_lerp(a, _lerp(a, b / octave_scale, amplitude), rmd) for a, b in zip(pos, op)]
    if normalize:
        half = 0.5 + 0.5 * randomness
        max_distance = _distance([half] * dim, metric, exponent) * (2.0 if feature == 'F2' else 1.0)
        dist = dist / (max_amplitude * max_distance)
        color = color / max_amplitude
    if output == 'distance':
        return dist
    if output == 'color':
        return color
    pos = [np.where(scale != 0.0, q / np.where(scale != 0.0, scale, 1.0), 0.0) for q in pos]
    if dim == 2:
        pos.append(np.zeros_like(pos[0]))
    return np.stack(np.broadcast_arrays(*pos), axis=-1)


# --- Wave, Magic (svm/wave.h, svm/magic.h) ----------------------------------------------------------------------

@kernel("tex.wave")
def wave(ctx, vector, scale, distortion, detail_scale, detail_roughness, phase, wave_type, direction, profile,
         detail):
    """Wave Texture (Cycles' svm_wave) at p = (vector scale + 1e-6) 0.999999: n = 20 x (Bands) the coordinate
    along the direction (Diagonal: 10 (x + y + z)) or (Rings) the distance from the axis (Spherical: the origin),
    plus phase and distortion x (2 fBm(p detail_scale) - 1) (normalized fBm, lacunarity 2); Sine
    0.5 + 0.5 sin(n - pi/2), Saw frac(n / 2pi), Triangle 2 |n/2pi - round(n/2pi)|. ``detail`` constant."""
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
        f = fbm([q[..., 0], q[..., 1], q[..., 2]], float(np.clip(detail, 0.0, 15.0)),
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
        n = (_u32(n) + _U32(1013)) & _U32(0x7fffffff)
        n = (n >> _U32(13)) ^ n
        nn = (n * (n * n * _U32(60493) + _U32(19990303)) + _U32(1376312589)) & _U32(0x7fffffff)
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
