"""Stratified sampling (Owen-scrambled Sobol by hashing): one sample per cell, range, decorrelation, convergence."""
import numpy as np
import pytest

from engine_core.sampling import sobol
from engine_core.sampling.sampler import Sampler


def _points(pixel, n, dim, seed=0):
    s = Sampler(stratified=True)
    keys = s.keys(seed, np.full(n, pixel), np.arange(n, dtype=np.uint64))
    return s.get2d(keys, dim)


@pytest.mark.parametrize("k", [2, 4, 6, 8])
def test_one_sample_per_elementary_interval(k):
    n = 1 << k
    for pixel in (0, 1, 12345):
        for dim in (0, 2, 8):
            u = _points(pixel, n, dim)
            for a in range(k + 1):                        # every 2^a x 2^(k-a) grid of n cells
                gx, gy = 1 << a, 1 << (k - a)
                cells = (u[:, 0] * gx).astype(int) * gy + (u[:, 1] * gy).astype(int)
                assert len(np.unique(cells)) == n, (pixel, dim, gx, gy)


def test_independent_sampling_is_not_stratified():
    # negative control: the same check fails for independent hashing
    s = Sampler(stratified=False)
    keys = s.keys(0, np.zeros(64, int), np.arange(64, dtype=np.uint64))
    u = s.get2d(keys, 0)
    cells = (u[:, 0] * 8).astype(int) * 8 + (u[:, 1] * 8).astype(int)
    assert len(np.unique(cells)) < 64


def test_one_dimensional_strata_and_range():
    s = Sampler(stratified=True)
    keys = s.keys(3, np.full(256, 7), np.arange(256, dtype=np.uint64))
    for dim in (2, 5, 13):
        u = s.get1d(keys, dim)
        assert len(np.unique((u * 256).astype(int))) == 256
    big = s.keys(1, np.arange(1 << 16), np.zeros(1 << 16, np.uint64))
    u = s.get2d(big, 0)
    assert u.dtype == np.float32 and u.min() >= 0.0 and u.max() < 1.0


def test_dimension_pairs_and_pixels_are_decorrelated():
    n = 1 << 12
    a, b = _points(5, n, 2), _points(5, n, 4)
    c = _points(6, n, 2)
    for x, y in ((a[:, 0], b[:, 0]), (a[:, 1], b[:, 1]), (a[:, 0], c[:, 0]), (a[:, 0], a[:, 1])):
        assert abs(np.corrcoef(x, y)[0, 1]) < 5 / np.sqrt(n)


def test_table_sobol_matches_bitwise_definition():
    v = sobol._sobol_dim1_matrix()
    idx = np.random.default_rng(0).integers(0, 2 ** 32, 5000, dtype=np.uint64).astype(np.uint32)
    ref = np.zeros(len(idx), np.uint32)
    for j in range(32):
        ref ^= np.where((idx >> np.uint32(j)) & np.uint32(1), v[j], np.uint32(0)).astype(np.uint32)
    assert np.array_equal(ref, sobol.sobol_dim1(idx))


def _rmse_slope(stratified, f, exact, ks=(2, 4, 6, 8), pixels=400):
    s = Sampler(stratified=stratified)
    rmse = []
    for k in ks:
        n = 1 << k
        pix = np.repeat(np.arange(pixels), n)
        keys = s.keys(11, pix, np.tile(np.arange(n, dtype=np.uint64), pixels))
        u = s.get2d(keys, 2).astype(np.float64)
        est = f(u).reshape(pixels, n).mean(axis=1)
        rmse.append(np.sqrt(np.mean((est - exact) ** 2)))
    return np.polyfit(np.log([1 << k for k in ks]), np.log(rmse), 1)[0]


def test_convergence_slope_is_steeper_than_monte_carlo():
    """Smooth integrand f = exp(u) sin(pi v): independent slope -0.5, stratified close to -1 or steeper."""
    def f(u):
        return np.exp(u[:, 0]) * np.sin(np.pi * u[:, 1])
    exact = (np.e - 1.0) * 2.0 / np.pi
    indep = _rmse_slope(False, f, exact)
    strat = _rmse_slope(True, f, exact)
    assert abs(indep + 0.5) < 0.06, indep
    assert strat < -0.9, strat
