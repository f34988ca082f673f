"""tools/bench/common.py and tools/references.py: the benchmark's error metrics on known arrays, the reference-noise correction on synthetic
data, the log-log fit and time-to-target, and the reference EXR round trip."""
import numpy as np
import pytest

from bench import common as bc
from references import write_reference


def test_rmse_and_relmse_on_known_arrays():
    ref = np.full((2, 2, 3), 1.0)
    x = ref.copy()
    x[0, 0, 0] = 3.0                                       # one channel of one pixel off by 2
    assert bc.mse(x, ref) == pytest.approx(4.0 / 12)
    assert bc.rmse(x, ref) == pytest.approx(np.sqrt(4.0 / 12))
    assert bc.rel_mse(x, ref) == pytest.approx(4.0 / 1.01 / 12)
    # the 0.01 offset: a black reference pixel weighs (x - 0)^2 / 0.01
    assert bc.rel_mse(np.full((1, 1, 3), 0.1), np.zeros((1, 1, 3))) == pytest.approx(1.0)
    assert bc.rmse(ref, ref) == 0.0 and bc.rel_mse(ref, ref) == 0.0


def test_nan_reference_pixels_are_left_out():
    ref = np.array([[[1.0, 1.0, 1.0], [np.nan, np.nan, np.nan]]])
    x = np.array([[[2.0, 2.0, 2.0], [100.0, 100.0, 100.0]]])
    assert bc.mse(x, ref) == pytest.approx(1.0)
    with pytest.raises(ValueError):
        bc.mse(x[:, :1], ref)


def test_noise_correction_is_unbiased_on_synthetic_data():
    """x = truth + noise of variance s_x^2; reference = truth + noise of variance v (known per pixel). Averaged
    over trials the corrected MSE equals s_x^2 and the corrected relMSE the true relMSE; the raw ones are
    biased up by v (the negative control)."""
    rng = np.random.default_rng(11)
    h, w, trials = 32, 32, 400
    truth = rng.uniform(0.05, 2.0, (h, w, 3))
    sx = 0.1 * truth                                        # the image's per-pixel noise
    v = (0.04 * truth) ** 2                                 # the reference's variance (16 % of the image's)
    true_mse = np.mean(sx ** 2)
    true_rel = np.mean(sx ** 2 / (truth ** 2 + 0.01))
    raw, cor, raw_rel, cor_rel = [], [], [], []
    for _ in range(trials):
        x = truth + sx * rng.standard_normal(truth.shape)
        ref = truth + np.sqrt(v) * rng.standard_normal(truth.shape)
        raw.append(bc.mse(x, ref))
        cor.append(bc.mse(x, ref, v))
        raw_rel.append(bc.rel_mse(x, ref))
        cor_rel.append(bc.rel_mse(x, ref, v))
    se = np.std(cor) / np.sqrt(trials)
    assert abs(np.mean(cor) - true_mse) < 4 * se, (np.mean(cor), true_mse, se)
    assert np.mean(raw) - true_mse > 20 * se                 # uncorrected: biased by mean(v)
    assert np.mean(raw) == pytest.approx(true_mse + np.mean(v), rel=0.01)
    # relMSE: the residual bias is second order in the reference's noise (~4 v / r^2 = 0.6 % here); raw: +16 %
    assert np.mean(cor_rel) == pytest.approx(true_rel, rel=0.01)
    assert np.mean(raw_rel) > 1.12 * true_rel


def test_noise_correction_with_an_estimated_variance_stays_unbiased():
    """In practice v is itself estimated from K seeds (sample variance / K): still unbiased for the MSE."""
    rng = np.random.default_rng(12)
    truth = rng.uniform(0.1, 1.0, (24, 24, 3))
    k, sigma_seed, sx, trials = 4, 0.2, 0.05, 300
    cor = []
    for _ in range(trials):
        seeds = truth + sigma_seed * rng.standard_normal((k,) + truth.shape)
        ref, v_hat = seeds.mean(axis=0), seeds.var(axis=0, ddof=1) / k
        x = truth + sx * rng.standard_normal(truth.shape)
        cor.append(bc.mse(x, ref, v_hat))
    se = np.std(cor) / np.sqrt(trials)
    assert abs(np.mean(cor) - sx ** 2) < 4 * se


def test_errors_dict_and_reference_round_trip(tmp_path):
    mean = np.random.default_rng(1).uniform(0.0, 2.0, (5, 7, 3))
    mean[0, 0] = np.nan
    var = np.full_like(mean, 1e-3)
    path = tmp_path / "scene.exr"
    write_reference(path, mean, np.sqrt(var), "cycles", "test reference", "test")
    ref = bc.load_reference("scene", tmp_path)
    assert ref.kind == "cycles" and ref.comment == "test reference"
    assert np.isnan(ref.mean[0, 0]).all() and np.allclose(ref.mean[1:], mean[1:], rtol=1e-7)
    assert np.allclose(ref.var, 1e-3, rtol=1e-3)                # stored in half precision
    e = bc.errors(np.nan_to_num(mean) + 0.1, ref)
    assert e["rmse_raw"] == pytest.approx(0.1, rel=1e-5)
    assert e["rmse"] == pytest.approx(np.sqrt(0.01 - 1e-3), rel=1e-3)
    with pytest.raises(FileNotFoundError):
        bc.load_reference("missing", tmp_path)


def test_loglog_fit_and_time_to_target():
    t = np.array([1.0, 2.0, 4.0, 8.0, 16.0])
    err = 0.05 / t                                         # relMSE ~ 1/t
    slope, intercept = bc.loglog_fit(t, err)
    assert slope == pytest.approx(-1.0) and np.exp(intercept) == pytest.approx(0.05)
    how, t1 = bc.time_to_target(t, err, 1e-2)              # 5 s, between the measured 4 and 8
    assert how == "measured" and t1 == pytest.approx(5.0)
    how, t2 = bc.time_to_target(t, err, 1e-3)              # 50 s, beyond the data: the fit extrapolates
    assert how == "fit" and t2 == pytest.approx(50.0)
    how, _ = bc.time_to_target(t, np.full(5, 0.1), 1e-3)   # flat: no estimate
    assert how == "none"
    how, t3 = bc.time_to_target(t, err, 0.1)               # the fastest render is already below: a bound
    assert how == "below" and t3 == 1.0
    assert np.isnan(bc.loglog_fit([1.0], [1.0])[0])


def test_markdown_helpers():
    table = bc.md_table(["a", "b"], [[1, "x"], [2, "y"]])
    assert table.splitlines() == ["| a | b |", "|---|---|", "| 1 | x |", "| 2 | y |"]
    assert bc.fmt(None) == "—" and bc.fmt(float("nan")) == "—" and bc.fmt(0.012345) == "0.0123"
