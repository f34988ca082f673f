"""The knobs benchmark's statistics (tools/bench/knobs.py) on synthetic images with known bias and variance."""
import numpy as np
import pytest

from bench import knobs as bk


def _renders(rng, truth, sigma, k):
    return truth[None] + sigma * rng.standard_normal((k,) + truth.shape)


def test_decompose_recovers_known_bias_and_variance():
    rng = np.random.default_rng(1)
    ref_true = rng.uniform(0.1, 1.0, (64, 64, 3))
    bias, sigma, ref_sigma, k = 0.05, 0.2, 0.03, 8
    images = _renders(rng, ref_true + bias, sigma, k)
    ref = ref_true + ref_sigma * rng.standard_normal(ref_true.shape)      # a noisy reference, its noise known
    out = bk.decompose(images, ref, np.full(ref.shape, ref_sigma ** 2))
    assert out["variance"] == pytest.approx(sigma ** 2, rel=0.03)
    assert abs(out["bias2"] - bias ** 2) < 4 * out["bias2_se"]
    assert out["bias2_se"] < 0.1 * bias ** 2
    assert out["mse"] == pytest.approx(sigma ** 2 + bias ** 2, rel=0.05)
    assert out["mean_bias"] == pytest.approx(bias / ref_true.mean(), abs=4 * out["mean_bias_se"])


def test_decompose_unbiased_renderer_gives_zero_bias2():
    """Without the -s²/K and -v corrections bias² would be sigma²/K + v = 0.0059 here: they must be removed."""
    rng = np.random.default_rng(2)
    ref_true = rng.uniform(0.1, 1.0, (48, 48, 3))
    images = _renders(rng, ref_true, 0.2, 8)
    ref = ref_true + 0.04 * rng.standard_normal(ref_true.shape)
    out = bk.decompose(images, ref, np.full(ref.shape, 0.04 ** 2))
    assert abs(out["bias2"]) < 4 * out["bias2_se"]
    assert abs(out["bias2"]) < 0.1 * (0.2 ** 2 / 8 + 0.04 ** 2)
    naive = bk.decompose(images, ref)                                       # reference noise not subtracted
    assert naive["bias2"] == pytest.approx(0.04 ** 2, rel=0.1)


def test_decompose_weights_match_relmse():
    rng = np.random.default_rng(3)
    ref = rng.uniform(0.0, 2.0, (32, 32, 3))
    images = _renders(rng, ref, 0.1, 16)
    w = bk.rel_weights(ref)
    out = bk.decompose(images, ref, weights=w)
    direct = np.mean((images - ref) ** 2 * w)                               # relMSE of one render, averaged
    assert out["variance"] + out["bias2"] == pytest.approx(direct, rel=0.05)
    assert out["variance"] == pytest.approx(np.mean(0.01 * w), rel=0.05)


def test_decompose_needs_two_renders():
    with pytest.raises(ValueError):
        bk.decompose(np.zeros((1, 2, 2, 3)), np.zeros((2, 2, 3)))


def test_downscale_mean_and_variance():
    rng = np.random.default_rng(4)
    mean = rng.uniform(size=(8, 8, 3))
    var = np.full((8, 8, 3), 0.4)
    m2, v2 = bk.downscale(mean, var, 2)
    assert m2.shape == (4, 4, 3)
    assert m2[1, 2, 0] == pytest.approx(mean[2:4, 4:6, 0].mean())
    assert np.allclose(v2, 0.1)                      # a mean of 4 independent pixels: variance / 4
    assert bk.downscale(mean, var, 1)[0] is mean
    with pytest.raises(ValueError):
        bk.downscale(mean[:7], var[:7], 2)


def test_configs_cover_every_level_and_mark_the_default():
    default = {"max_bounces": 8, "estimator": "PATH", "clamp_direct": 0.0, "clamp_indirect": 0.0,
               "light_samples": 1, "stratified": True, "rr_depth": 3}
    rows = bk.configs(default)
    levels = {knob: [lv for k, lv, _ in rows if k == knob] for knob, _, _ in bk.KNOBS}
    assert levels["max_bounces"] == [8, 0, 1, 2, 4, 12]                  # the default's level is added first
    assert levels["rr_depth"] == [1, 3, 8]
    clamp = [o for k, _, o in rows if k == "clamp"]
    assert all(o["clamp_direct"] == o["clamp_indirect"] for o in clamp)
    keys = {bk.settings_key(default, o) for _, _, o in rows}
    default_rows = [r for r in rows if bk.settings_key(default, r[2]) == bk.settings_key(default, {})]
    assert len(default_rows) == len(bk.KNOBS)                             # one per knob, rendered once
    assert len(keys) == len(rows) - len(bk.KNOBS) + 1


def test_efficiency_relative_to_default():
    assert bk.efficiency(1.0, 2.0, 1.0, 2.0) == pytest.approx(1.0)
    assert bk.efficiency(0.5, 2.0, 1.0, 2.0) == pytest.approx(2.0)       # half the error at equal time
    assert bk.efficiency(1.0, 4.0, 1.0, 2.0) == pytest.approx(0.5)       # twice the time at equal error
    assert np.isnan(bk.efficiency(0.0, 1.0, 1.0, 1.0))


def test_decompose_leaves_out_nan_reference_pixels():
    rng = np.random.default_rng(5)
    ref = rng.uniform(0.2, 1.0, (16, 16, 3))
    images = _renders(rng, ref, 0.1, 4)
    full = bk.decompose(images, ref)
    ref_nan = ref.copy()
    ref_nan[:4] = np.nan
    images[:, :4] = 1e6                                 # garbage where the reference has no value
    part = bk.decompose(images, ref_nan)
    assert np.isfinite(part["bias2"]) and part["variance"] < 2 * full["variance"]
