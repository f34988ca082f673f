"""Voronoi Texture with Cycles' values (svm/voronoi.h): F1 / F2 over the 3^D cell neighbourhood in 2D and 3D, the
four distance metrics, and the fractal sum over octaves.

Feature points are hashed from their integer cells by PCG (Cycles of Blender 5.0+) or lookup3 of the cells as
floats (earlier Cycles), both in hashes.py; distances and the fractal sum run in float64.
"""
import numpy as np

from .expr import kernel
from .hashes import hash_float, hash_int_to_float
from .noise import lerp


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
            pos = [lerp(a, b / octave_scale, amplitude) for a, b in zip(pos, op)]
            octave_scale *= lacunarity
            amplitude *= roughness
        else:
            rmd = detail - np.floor(detail)
            if rmd != 0.0:
                max_amplitude = lerp(max_amplitude, max_amplitude + amplitude, rmd)
                dist = lerp(dist, dist + od * amplitude, rmd)
                color = lerp(color, color + oc * amplitude, rmd)
                pos = [lerp(a, lerp(a, b / octave_scale, amplitude), rmd) for a, b in zip(pos, op)]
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
