"""The equal-spp part's arithmetic (tools/bench/equal_spp.py), without bpy: per-pixel relMSE as common.rel_mse,
region shares that sum to the image's relMSE, and a bootstrap interval that covers the true ratio."""
import numpy as np
import pytest

from bench import common as bc
from bench.equal_spp import pixel_rel_mse, ratio_interval, region_shares


def test_pixel_rel_mse_averages_to_common_rel_mse():
    rng = np.random.default_rng(1)
    ref = rng.uniform(0.0, 2.0, (6, 5, 3))
    var = rng.uniform(0.0, 1e-3, ref.shape)
    x = ref + rng.normal(0.0, 0.1, ref.shape)
    assert pixel_rel_mse(x, ref, var).shape == (6, 5)
    assert np.isclose(pixel_rel_mse(x, ref, var).mean(), bc.rel_mse(x, ref, var), rtol=1e-12)


def test_region_shares_sum_to_the_image_and_leave_out_nan_pixels():
    e = np.array([[1.0, 2.0], [3.0, np.nan]])
    index = np.array([[0, 1], [1, 1]])
    shares = region_shares(e, index, ["world", "ball"])
    assert shares == {"world": pytest.approx(1 / 3), "ball": pytest.approx(5 / 3)}
    assert sum(shares.values()) == pytest.approx(np.nanmean(e))


def test_ratio_interval_covers_the_true_ratio_and_narrows_with_seeds():
    rng = np.random.default_rng(2)
    covered, widths = 0, {}
    for n in (8, 128):
        for trial in range(100):
            a = rng.exponential(1.1, n)          # heavy-ish tails, as fireflies give; true ratio 1.1
            b = rng.exponential(1.0, n)
            ratio, lo, hi = ratio_interval(a, b, rng, resamples=400)
            assert lo <= ratio <= hi
            covered += n == 128 and lo <= 1.1 <= hi
            widths.setdefault(n, []).append(hi - lo)
    assert covered >= 85                          # a 95 % interval (the bootstrap runs a little narrow)
    assert np.median(widths[128]) < 0.4 * np.median(widths[8])


def test_ratio_interval_is_nan_without_a_positive_denominator_and_widens_with_the_level():
    rng = np.random.default_rng(3)
    assert all(np.isnan(x) for x in ratio_interval([1.0, 2.0], [0.0, -1e-9], rng))
    a, b = rng.exponential(1.0, 32), rng.exponential(1.0, 32)
    _, lo, hi = ratio_interval(a, b, np.random.default_rng(4), resamples=2000)
    _, wlo, whi = ratio_interval(a, b, np.random.default_rng(4), resamples=2000, level=1 - 0.05 / 6)
    assert wlo < lo and whi > hi


def test_cycles_seeds_stay_apart_from_the_references():
    from bench import equal_spp
    with pytest.raises(SystemExit):
        equal_spp.main(["--seeds", str(equal_spp._reference_seed0() + 1)])
    assert equal_spp._reference_seed0() >= 1000
