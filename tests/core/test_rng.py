"""Counter-based random numbers: range, uniformity, independence of keys and evaluation order."""
import numpy as np

from engine_core.sampling import rng


def test_uniform_range_never_one():
    keys = rng.path_keys(7, np.arange(1 << 20), np.zeros(1 << 20, np.uint64))
    u = rng.uniform(keys, 3)
    assert u.dtype == np.float32
    assert u.min() >= 0.0 and u.max() < 1.0
    assert u.max() <= 1.0 - 2.0 ** -24


def test_uniform_chi_square():
    n, bins = 1 << 20, 101
    keys = rng.path_keys(1, np.arange(n) % 4096, np.arange(n) // 4096)
    counts = np.bincount((rng.uniform(keys, 5) * bins).astype(int), minlength=bins)
    expected = n / bins
    chi2 = ((counts - expected) ** 2 / expected).sum()
    # 100 dof: the 1 - 2.5e-4 quantile is about 155
    assert chi2 < 155, chi2
    # negative control: a 2 % deficit in one half is detected
    biased = counts.astype(float).copy()
    biased[:50] *= 0.98
    assert ((biased - expected) ** 2 / expected).sum() > 155


def test_dimensions_and_samples_are_uncorrelated():
    n = 1 << 18
    keys = rng.path_keys(3, np.arange(n), np.full(n, 5, np.uint64))
    a, b = rng.uniform(keys, 0), rng.uniform(keys, 1)
    assert abs(np.corrcoef(a, b)[0, 1]) < 5 / np.sqrt(n)
    next_sample = rng.uniform(rng.path_keys(3, np.arange(n), np.full(n, 6, np.uint64)), 0)
    assert abs(np.corrcoef(a, next_sample)[0, 1]) < 5 / np.sqrt(n)


def test_value_depends_only_on_its_key():
    pixel = np.arange(1000)
    sample = np.full(1000, 42, np.uint64)
    whole = rng.uniform(rng.path_keys(9, pixel, sample), 11)
    parts = np.concatenate([rng.uniform(rng.path_keys(9, pixel[i:i + 7], sample[i:i + 7]), 11)
                            for i in range(0, 1000, 7)])
    assert np.array_equal(whole, parts)
    shuffled = np.random.default_rng(0).permutation(1000)
    assert np.array_equal(rng.uniform(rng.path_keys(9, pixel[shuffled], sample[shuffled]), 11), whole[shuffled])


def test_streams_do_not_repeat_at_large_sample_indices():
    pixel = np.zeros(4, np.int64)
    for base in (1 << 24, 1 << 32):
        s = np.array([base - 1, base, base + 1, 0], np.uint64)
        u = rng.uniform(rng.path_keys(0, pixel, s), 0)
        assert len(np.unique(u)) == 4
    # a sample index of 2^32 is not folded onto sample 0
    a = rng.uniform(rng.path_keys(0, np.arange(4096), np.zeros(4096, np.uint64)), 0)
    b = rng.uniform(rng.path_keys(0, np.arange(4096), np.full(4096, 1 << 32, np.uint64)), 0)
    assert not np.array_equal(a, b)
