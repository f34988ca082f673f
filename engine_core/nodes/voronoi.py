"""Voronoi Texture with Cycles' values (svm/voronoi.h): F1 / F2 over the 3^D cell neighbourhood in 2D and 3D, the
four distance metrics, and the fractal sum over octaves.

Feature points are hashed from their integer cells by PCG (Cycles of Blender 5.0+) or lookup3 of the cells as
floats (earlier Cycles), both in hashes.py; distances and the fractal sum run in float64.
"""
import numpy as np

from .expr import kernel
from .hashes import hash_float, hash_int_to_float
from .noise import clamp_detail, lerp


def _distance(d, metric, exponent):
    """Cycles' voronoi_distance of offset components d (list of arrays)."""
    if metric == 'MANHATTAN':
        return sum(np.abs(c) for c in d)
    if metric == 'CHEBYCHEV':
        return np.maximum.reduce([np.abs(c) for c in d])
    if metric == 'MINKOWSKI':
        return sum(np.abs(c) ** exponent for c in d) ** (1.0 / exponent)
    return np.sqrt(sum(c * c for c in d))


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


def _select(mask, new, old):
    """``new`` where ``mask`` (() or (N,)) holds, else ``old``; colours (N, 3) take the mask per row."""
    new, old = np.asarray(new), np.asarray(old)
    return np.where(mask[..., None] if max(new.ndim, old.ndim) > mask.ndim else mask, new, old)


def _step(full, blend, old, summed, mixed):
    """A running sum after one octave: ``summed`` where the octave is whole, ``mixed`` (None: no hit blends)
    where it is the fractional one, else ``old`` (the hit's octaves are done)."""
    if np.all(full):
        return summed
    return _select(full, summed, old if mixed is None else _select(blend, mixed, old))


def voronoi_texture(ctx, vector, scale, roughness, lacunarity, exponent, randomness, dimensions, feature, metric,
                    detail, normalize, output, cell_hash='pcg'):
    """Voronoi Texture (Cycles' svm_node_tex_voronoi -> fractal_voronoi_x_fx, F1/F2, 2D/3D): over octaves
    i <= detail (coordinate x lacunarity^i, amplitude roughness^i) the sums of the feature point's distance and
    cell colour, its position mixed by amplitude (each octave's divided by its lacunarity^i); the octave
    ceil(detail) of a fractional detail blended in by the fraction; detail, roughness or lacunarity 0 give the
    first octave alone. normalize divides by the amplitude sum and the largest possible distance; the position
    is divided by scale (0 where scale is 0). Every float input may vary per hit, () or (N,): detail clamped to
    [0, 15], roughness and randomness to [0, 1] as Cycles clamps them; the loop runs to the largest detail and
    each hit keeps its own octaves (masked). ``cell_hash``: 'pcg' (Cycles of Blender 5.0+ hashes integer cells
    by PCG) or 'lookup3' (earlier Cycles)."""
    detail = clamp_detail(detail)
    roughness = np.clip(np.asarray(roughness, np.float64), 0.0, 1.0)
    lacunarity = np.asarray(lacunarity, np.float64)
    randomness = np.clip(np.asarray(randomness, np.float64), 0.0, 1.0)
    scale = np.asarray(scale, np.float64)
    v = np.asarray(vector, np.float64) * scale[..., None]
    dim = 2 if dimensions == '2D' else 3
    coord = [v[..., k] for k in range(dim)]
    # a zero input stops Cycles' loop after the first octave, whose sums equal that octave's values exactly
    detail = np.where((detail == 0.0) | (roughness == 0.0) | (lacunarity == 0.0), 0.0, detail)
    top = np.ceil(detail)
    rmd = detail - np.floor(detail)
    amplitude, max_amplitude, octave_scale = 1.0, 0.0, 1.0
    dist, color, pos = 0.0, 0.0, [0.0] * dim
    for i in range(int(np.max(top, initial=0.0)) + 1):
        od, oc, op = voronoi_f([c * octave_scale for c in coord], feature, metric, exponent, randomness,
                               cell_hash)
        full = i <= detail
        blend = ~full & (i <= top) & (rmd != 0.0)           # the fractional octave ceil(detail)
        summed = (max_amplitude + amplitude, dist + od * amplitude, color + oc * np.asarray(amplitude)[..., None],
                  [lerp(a, b / octave_scale, amplitude) for a, b in zip(pos, op)])
        mixed = None
        if np.any(blend):
            mixed = (lerp(max_amplitude, summed[0], rmd), lerp(dist, summed[1], rmd),
                     lerp(color, summed[2], np.asarray(rmd)[..., None]),
                     [lerp(a, q, rmd) for a, q in zip(pos, summed[3])])
        max_amplitude, dist, color = (_step(full, blend, old, new, None if mixed is None else mixed[k])
                                      for k, (old, new) in enumerate(zip((max_amplitude, dist, color), summed)))
        pos = [_step(full, blend, a, q, None if mixed is None else mixed[3][k])
               for k, (a, q) in enumerate(zip(pos, summed[3]))]
        more = i + 1 <= top                  # a hit with no octave left keeps its scale (a zero input stays 1)
        octave_scale = np.where(more, octave_scale * lacunarity, octave_scale)
        amplitude = np.where(more, amplitude * roughness, amplitude)
    if normalize:
        half = 0.5 + 0.5 * randomness
        max_distance = _distance([half] * dim, metric, exponent) * (2.0 if feature == 'F2' else 1.0)
        dist = dist / (max_amplitude * max_distance)
        color = color / np.asarray(max_amplitude)[..., None]
    if output == 'distance':
        return dist
    if output == 'color':
        return color
    pos = [np.where(scale != 0.0, q / np.where(scale != 0.0, scale, 1.0), 0.0) for q in pos]
    if dim == 2:
        pos.append(np.zeros_like(pos[0]))
    return np.stack(np.broadcast_arrays(*pos), axis=-1)


@kernel("tex.voronoi")
def voronoi_kernel(ctx, vector, scale, detail, roughness, lacunarity, exponent, randomness, dimensions, feature,
                   metric, normalize, output, cell_hash='pcg'):
    """The Voronoi Texture kernel: voronoi_texture with every float input positional (each () or (N,))."""
    return voronoi_texture(ctx, vector, scale, roughness, lacunarity, exponent, randomness, dimensions, feature,
                           metric, detail, normalize, output, cell_hash)
