"""Procedural texture kernels (engine_core/nodes/hashes.py, noise.py, voronoi.py, patterns.py) against closed
forms and an independent scalar lookup3: the vectorised uint32 hash equals a plain-integer transcription of
Jenkins' lookup3 word by word; Perlin noise vanishes on the lattice and stays in range; Voronoi with Randomness 0
puts the feature points on the integer lattice, so F1 is the distance to the nearest lattice point in each
metric; Checker and Gradient follow their formulas. (Agreement with Cycles' own values:
tests/addon/test_nodes_procedural.py.)"""
import numpy as np
import pytest

from engine_core.nodes import hashes, noise, patterns, voronoi

M = 0xFFFFFFFF


def _rot(x, k):
    return ((x << k) | (x >> (32 - k))) & M


def lookup3(*keys):
    """Jenkins' lookup3 hashword of 1-4 words with initval 13 (Python integers, one key at a time)."""
    a = b = c = (0xdeadbeef + (len(keys) << 2) + 13) & M
    k = list(keys)
    if len(k) == 4:
        a, b, c = (a + k[0]) & M, (b + k[1]) & M, (c + k[2]) & M
        for r1, r2, r3 in ((4, 6, 8), (16, 19, 4)):      # lookup3's mix(): two rounds of three rotations
            a = ((a - c) & M) ^ _rot(c, r1); c = (c + b) & M
            b = ((b - a) & M) ^ _rot(a, r2); a = (a + c) & M
            c = ((c - b) & M) ^ _rot(b, r3); b = (b + a) & M
        k = [k[3]]
    for i, key in enumerate(k):
        if i == 0:
            a = (a + key) & M
        elif i == 1:
            b = (b + key) & M
        else:
            c = (c + key) & M
    for x, y, r in (("c", "b", 14), ("a", "c", 11), ("b", "a", 25), ("c", "b", 16), ("a", "c", 4), ("b", "a", 14),
                    ("c", "b", 24)):
        v = {"a": a, "b": b, "c": c}
        v[x] = ((v[x] ^ v[y]) - _rot(v[y], r)) & M
        a, b, c = v["a"], v["b"], v["c"]
    return c


def test_hash_matches_scalar_lookup3():
    rng = np.random.default_rng(7)
    keys = rng.integers(0, 2 ** 32, size=(64, 4), dtype=np.uint64).astype(np.uint32)
    for n in (1, 2, 3, 4):
        got = hashes.hash_uint(*[keys[:, i] for i in range(n)])
        want = [lookup3(*[int(k) for k in row[:n]]) for row in keys]
        assert got.tolist() == want, n
    bad = hashes.hash_uint(keys[:, 0] + np.uint32(1))                    # negative control: a different key
    assert (bad != hashes.hash_uint(keys[:, 0])).all()


def test_hash_float_range_and_bits():
    x = np.linspace(-10, 10, 1001)
    h = hashes.hash_float(x)
    assert h.min() >= 0.0 and h.max() <= 1.0 and 0.4 < h.mean() < 0.6
    # the float32 bit pattern is hashed: 0.1 (float64) and float32(0.1) hash alike, nextafter does not
    assert hashes.hash_float(0.1)[0] == hashes.hash_float(np.float32(0.1))[0]
    assert hashes.hash_float(np.nextafter(np.float32(0.1), np.float32(1)))[0] != hashes.hash_float(0.1)[0]


@pytest.mark.parametrize("dim", [1, 2, 3, 4])
def test_perlin_zero_on_lattice_and_bounded(dim):
    rng = np.random.default_rng(dim)
    lattice = [rng.integers(-50, 50, 200).astype(np.float64) for _ in range(dim)]
    assert np.abs(noise.snoise(lattice)).max() == 0.0
    p = [rng.uniform(-20, 20, 20000) for _ in range(dim)]
    v = noise.snoise(p)
    assert np.abs(v).max() <= 1.05 and v.std() > 0.1
    eps = 1e-6                                                        # continuous (C2 fade)
    assert np.abs(noise.snoise([c + eps for c in p]) - v).max() < 1e-4


def test_fbm_closed_forms():
    p = [np.linspace(0.1, 7.3, 50), np.linspace(-3, 2, 50), np.full(50, 0.37)]
    s = noise.snoise(p)
    assert np.allclose(noise.fbm(p, 0.0, 0.5, 2.0, True), 0.5 * s + 0.5, atol=1e-15)
    two = noise.fbm(p, 1.0, 0.5, 2.0, False)
    assert np.allclose(two, s + 0.5 * noise.snoise([2.0 * c for c in p]), atol=1e-15)
    half = noise.fbm(p, 0.5, 0.5, 2.0, False)                            # fractional detail blends linearly
    assert np.allclose(half, 0.5 * s + 0.5 * two, atol=1e-15)


@pytest.mark.parametrize("metric", ['EUCLIDEAN', 'MANHATTAN', 'CHEBYCHEV', 'MINKOWSKI'])
def test_voronoi_randomness_zero_is_the_lattice(metric):
    rng = np.random.default_rng(3)
    v = rng.uniform(-3, 3, (500, 3))
    scale, exponent = 1.7, 1.5
    q = v * scale
    d = q - np.round(q)
    want = {'EUCLIDEAN': np.linalg.norm(d, axis=1), 'MANHATTAN': np.abs(d).sum(1), 'CHEBYCHEV': np.abs(d).max(1),
            'MINKOWSKI': (np.abs(d) ** exponent).sum(1) ** (1 / exponent)}[metric]
    args = (v, np.float64(scale), 0.5, 2.0, exponent, 0.0, '3D', 'F1', metric, 0.0, False)
    assert np.allclose(voronoi.voronoi_texture(None, *args, 'distance'), want, atol=1e-12)
    if metric == 'EUCLIDEAN':
        pos = voronoi.voronoi_texture(None, *args, 'position')
        assert np.allclose(pos, np.round(q) / scale, atol=1e-12)
        wrong = voronoi.voronoi_texture(None, v, np.float64(scale), 0.5, 2.0, exponent, 0.3, '3D', 'F1', metric, 0.0,
                                  False, 'distance')                  # negative control: randomness 0.3
        assert not np.allclose(wrong, want, atol=1e-3)


def test_checker_and_gradient_formulas():
    v = np.array([[0.1, 0.1, 0.1], [0.3, 0.1, 0.1], [0.3, 0.3, 0.1], [0.1, 0.1, 0.3]])
    fac = patterns.checker(None, v, np.ones(3), np.zeros(3), np.float64(5.0), 'fac')
    assert fac.tolist() == [0.0, 1.0, 0.0, 1.0]          # cells (0,0,0) (1,0,0) (1,1,0) (0,0,1)
    x = np.linspace(-0.5, 1.5, 9)
    g = np.stack([x, 0.25 * np.ones(9), np.zeros(9)], -1)
    assert np.allclose(patterns.gradient(None, g, 'LINEAR'), np.clip(x, 0, 1))
    assert np.allclose(patterns.gradient(None, g, 'QUADRATIC'), np.clip(np.maximum(x, 0) ** 2, 0, 1))
    r = np.clip(x, 0, 1)
    assert np.allclose(patterns.gradient(None, g, 'EASING'), 3 * r * r - 2 * r ** 3)
    assert np.allclose(patterns.gradient(None, g, 'DIAGONAL'), np.clip((x + 0.25) / 2, 0, 1))
    assert np.allclose(patterns.gradient(None, g, 'RADIAL'), np.arctan2(0.25, x) / (2 * np.pi) + 0.5)
    n = np.linalg.norm(g, axis=1)
    assert np.allclose(patterns.gradient(None, g, 'SPHERICAL'), np.maximum(0.999999 - n, 0))
