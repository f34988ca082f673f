"""A per-hit Detail (a linked socket) in the fractal textures (engine_core/nodes/noise.py, voronoi.py,
patterns.py): at every hit the kernel fed an (N,) detail array gives the value the constant-detail kernel gives
for that hit's own detail, for integer and fractional details, 0, 15, and details outside [0, 15] (clamped as
Cycles clamps them), every fractal type and both outputs. Roughness, Lacunarity, Offset and Gain are per hit too.
(Agreement with Cycles of a detail driven across a plane: tests/addon/test_nodes_detail.py.)"""
import numpy as np
import pytest

from engine_core.nodes import noise, patterns, voronoi

DETAILS = np.array([0.0, 0.25, 0.5, 1.0, 1.5, 2.0, 2.75, 3.0, 4.5, 7.0, 14.5, 15.0, 15.0001, 16.0, 40.0, -0.5,
                    -3.0, 0.999, 1e-6])
CLAMPED = {15.0001: 15.0, 16.0: 15.0, 40.0: 15.0, -0.5: 0.0, -3.0: 0.0}


def _hits(n_per, seed=0):
    """Points, each detail repeated n_per times (so every detail meets several points)."""
    rng = np.random.default_rng(seed)
    detail = np.repeat(DETAILS, n_per)
    return rng.uniform(-2.0, 2.0, (detail.size, 3)), rng.uniform(-1.0, 1.0, detail.size), detail


def _per_detail(detail, one):
    """Each row of ``one(d)`` (the constant-detail kernel over all points) at the rows whose detail is d."""
    out = None
    for d in np.unique(detail):
        rows = detail == d
        value = np.asarray(one(d))
        out = np.zeros(value.shape) if out is None else out
        out[rows] = value[rows]
    return out


@pytest.mark.parametrize("noise_type", ['FBM', 'MULTIFRACTAL', 'HYBRID_MULTIFRACTAL', 'RIDGED_MULTIFRACTAL',
                                        'HETERO_TERRAIN'])
@pytest.mark.parametrize("dims", ['1D', '3D', '4D'])
def test_noise_per_hit_detail(noise_type, dims):
    vec, w, detail = _hits(12, seed=len(dims) + len(noise_type))
    for normalize, output in ((True, 'color'), (False, 'fac')):
        def run(d, roughness=0.6):
            return noise.noise_texture(None, vec, w, np.float64(2.3), d, roughness, np.float64(2.1),
                                       np.float64(0.8), np.float64(1.4), np.float64(0.3), dims, noise_type,
                                       normalize, output)
        got = run(detail)
        want = _per_detail(detail, lambda d: run(np.float64(d)))
        assert np.array_equal(got, want), np.abs(got - want).max()
        for d, c in CLAMPED.items():                             # outside [0, 15] clamps as Cycles does
            rows = detail == d
            assert np.array_equal(got[rows], run(np.float64(c))[rows])
        # negative control: every hit at the mean detail differs where the details differ
        wrong = run(np.float64(detail.mean()))
        assert not np.allclose(wrong, want, atol=1e-6)


def test_noise_fractional_detail_blends_octaves():
    """Cycles' fbm of detail k + f is (1 - f) fbm(k) + f fbm(k + 1) (unnormalized), per hit."""
    vec, w, _ = _hits(3)
    n = vec.shape[0]
    frac = np.linspace(0.05, 0.95, n)
    k = np.arange(n) % 5
    p = [vec[:, 0], vec[:, 1], vec[:, 2]]
    got = noise.fbm(p, k + frac, 0.5, 2.0, False)
    lo, hi = noise.fbm(p, k.astype(float), 0.5, 2.0, False), noise.fbm(p, k + 1.0, 0.5, 2.0, False)
    assert np.allclose(got, (1 - frac) * lo + frac * hi, atol=1e-12)


def test_noise_per_hit_roughness_lacunarity_offset_gain():
    vec, w, detail = _hits(4, seed=5)
    n = detail.size
    rough, lac = np.linspace(0.1, 0.9, n), np.linspace(1.5, 3.0, n)
    off, gain = np.linspace(0.2, 1.2, n), np.linspace(0.5, 2.5, n)
    for nt in ('FBM', 'HYBRID_MULTIFRACTAL', 'RIDGED_MULTIFRACTAL', 'HETERO_TERRAIN'):
        got = noise.noise_texture(None, vec, w, np.float64(1.7), detail, rough, lac, off, gain, np.float64(0.0),
                                  '3D', nt, True, 'fac')
        for i in range(0, n, 7):
            one = noise.noise_texture(None, vec[i], w[i], np.float64(1.7), detail[i], rough[i], lac[i], off[i],
                                      gain[i], np.float64(0.0), '3D', nt, True, 'fac')
            assert got[i] == one, (nt, i)


@pytest.mark.parametrize("feature", ['F1', 'F2'])
@pytest.mark.parametrize("dims", ['2D', '3D'])
def test_voronoi_per_hit_detail(feature, dims):
    vec, _, detail = _hits(10, seed=2)
    n = detail.size
    for output, normalize in (('distance', True), ('color', False), ('position', True)):
        def run(d, roughness=np.float64(0.6), lacunarity=np.float64(2.2)):
            return voronoi.voronoi_kernel(None, vec, np.float64(3.1), d, roughness, lacunarity, np.float64(0.8),
                                          np.float64(0.9), dims, feature, 'MINKOWSKI', normalize, output, 'pcg')
        got = run(detail)
        want = _per_detail(detail, lambda d: run(np.float64(d)))
        assert np.array_equal(got, want), (output, np.abs(got - want).max())
        for d, c in CLAMPED.items():
            rows = detail == d
            assert np.array_equal(got[rows], run(np.float64(c))[rows])
        assert not np.allclose(run(np.float64(detail.mean())), want, atol=1e-6)
    # per-hit roughness / lacunarity, including the zero inputs that stop after the first octave
    rough = np.where(np.arange(n) % 4 == 0, 0.0, np.linspace(0.2, 1.0, n))
    lac = np.where(np.arange(n) % 5 == 0, 0.0, np.linspace(1.5, 3.0, n))
    got = voronoi.voronoi_kernel(None, vec, np.float64(3.1), detail, rough, lac, np.float64(1.0), np.float64(1.0),
                                 dims, feature, 'EUCLIDEAN', True, 'distance', 'lookup3')
    for i in range(0, n, 5):
        one = voronoi.voronoi_kernel(None, vec[i], np.float64(3.1), detail[i], rough[i], lac[i], np.float64(1.0),
                                     np.float64(1.0), dims, feature, 'EUCLIDEAN', True, 'distance', 'lookup3')
        assert got[i] == one, i


def test_wave_per_hit_detail():
    vec, _, detail = _hits(12, seed=4)
    for profile in ('SIN', 'SAW'):
        def run(d):
            return patterns.wave(None, vec, np.float64(1.3), d, np.float64(3.0), np.float64(1.7), np.float64(0.6),
                                 np.float64(0.2), 'BANDS', 'DIAGONAL', profile)
        got = run(detail)
        want = _per_detail(detail, lambda d: run(np.float64(d)))
        assert np.array_equal(got, want)
        assert not np.allclose(run(np.float64(detail.mean())), want, atol=1e-6)


def test_constant_detail_over_points_matches_per_point():
    """A constant detail over a constant point folds (no hit axis) to the per-hit value at that point."""
    v = np.array([0.3, -0.7, 1.1])
    folded = noise.noise_texture(None, v, np.float64(0.0), np.float64(2.0), np.float64(3.5), np.float64(0.5),
                                 np.float64(2.0), np.float64(0.0), np.float64(1.0), np.float64(0.0), '3D', 'FBM',
                                 True, 'color')
    per_hit = noise.noise_texture(None, v, np.float64(0.0), np.float64(2.0), np.full(4, 3.5), np.float64(0.5),
                                  np.float64(2.0), np.float64(0.0), np.float64(1.0), np.float64(0.0), '3D', 'FBM',
                                  True, 'color')
    assert per_hit.shape == (4, 3)
    assert np.array_equal(per_hit, np.broadcast_to(folded.reshape(3), (4, 3)))
