"""Microfiber sheen (bsdfs/sheen.py) and its layer on the Principled BSDF (bsdfs/principled.py, SHEEN).

The lobe is checked against itself by independent routes: quadrature of pdf() and of f cos over the sphere, the
sampler's directions against pdf() by chi-square, the sampler's pdf and weight against pdf() and eval_f(). The
table's agreement with Cycles is tests/addon/test_sheen_cycles.py's (other scenes than the fitting data).
"""
import numpy as np
import pytest

from chi2 import chi2_directions, chi2_quantile, sphere_integral
from engine_core import Materials
from engine_core.bsdfs import principled, sheen
from engine_core.sampling import rng

CASES = [(mu, r) for r in (0.1, 0.3, 0.6, 1.0) for mu in (1.0, 0.5, 0.1)]


def _wo(mu, n, phi=0.0):
    s = np.sqrt(1.0 - mu * mu)
    return np.tile([s * np.cos(phi), s * np.sin(phi), mu], (n, 1))


def _params(mu, r, n):
    a, b, A = sheen.lookup(np.full(n, mu), np.full(n, r))
    return a, b, A


def _peak(mu, r):
    """Polar angle of the lobe's densest direction, for grading the quadrature (low roughness: near grazing)."""
    a, b, _ = _params(mu, r, 1)
    t = np.linspace(0.0, np.pi / 2, 2001)
    w = np.stack([-np.sin(t), np.zeros_like(t), np.cos(t)], 1)
    return t[np.argmax(sheen.density(np.full(len(t), a[0]), np.full(len(t), b[0]), w))]


@pytest.mark.parametrize("mu, r", CASES)
def test_pdf_integrates_to_one(mu, r):
    def pdf(w):
        a, b, _ = _params(mu, r, len(w))
        return sheen.pdf(a, b, _wo(mu, len(w)), w)
    total = sphere_integral(pdf, theta_peaks=(_peak(mu, r), np.pi / 2), phi_peaks=(np.pi,), n_theta=64, n_phi=64)
    assert total == pytest.approx(1.0, abs=2e-3)


def test_pdf_negative_control_a_wrong_normalisation_is_caught():
    """The quadrature can see a lobe whose density misses its a² (|det M⁻¹|): it then integrates to 1/a²."""
    mu, r = 0.5, 0.3
    a0, b0, _ = _params(mu, r, 1)
    def pdf(w):
        a, b = np.full(len(w), a0[0]), np.full(len(w), b0[0])
        return sheen.pdf(a, b, _wo(mu, len(w)), w) / (a * a)
    assert abs(sphere_integral(pdf, theta_peaks=(_peak(mu, r),), n_theta=64, n_phi=64) - 1.0) > 0.5


@pytest.mark.parametrize("mu, r", CASES)
def test_white_furnace_is_the_tabulated_albedo(mu, r):
    """∫ f cos θi dωi of a white sheen of weight 1 = A(mu, r): the lobe reflects exactly its albedo."""
    def f_cos(w):
        a, b, A = _params(mu, r, len(w))
        return sheen.eval_f(A[:, None] * np.ones((1, 3)), a, b, _wo(mu, len(w)), w)[:, 1] * np.abs(w[:, 2])
    A = sheen.albedo(np.array([mu]), np.array([r]))[0]
    total = sphere_integral(f_cos, theta_peaks=(_peak(mu, r), np.pi / 2), phi_peaks=(np.pi,), n_theta=64, n_phi=64)
    assert total == pytest.approx(A, abs=2e-3 * max(A, 1e-3))


def test_albedo_is_a_fraction_and_grows_with_roughness_at_normal_incidence():
    mu = np.repeat(np.linspace(0, 1, 33), 33)
    r = np.tile(np.linspace(0, 1, 33), 33)
    A = sheen.albedo(mu, r)
    assert np.all((A >= 0.0) & (A < 1.0))
    head_on = sheen.albedo(np.ones(5), np.array([0.2, 0.4, 0.6, 0.8, 1.0]))
    assert np.all(np.diff(head_on) > 0), head_on          # rough fibres catch light seen head-on; smooth ones don't


@pytest.mark.parametrize("mu, r", [(1.0, 0.5), (0.5, 0.3), (0.2, 1.0), (0.1, 0.1)])
def test_sampling_chi_square_pdf_and_weight(mu, r):
    n = 300_000
    keys = rng.path_keys(7, np.arange(n), np.zeros(n, np.uint64))
    a, b, A = _params(mu, r, n)
    weight = A[:, None] * np.array([[1.0, 0.5, 0.25]])
    wo = _wo(mu, n)
    wi, w, p = sheen.sample(weight, a, b, wo, rng.uniform2(keys, 1))
    assert np.all(np.isfinite(wi)) and np.allclose(np.linalg.norm(wi, axis=1), 1.0)
    assert np.all(wi[:, 2] > 0.0) and np.all(p > 0.0)
    stat, dof = chi2_directions(wi, lambda v: sheen.pdf(*_params(mu, r, len(v))[:2], _wo(mu, len(v)), v),
                                n_theta=21, n_phi=41, theta_max=np.pi / 2, theta_peaks=(_peak(mu, r),))
    assert stat < chi2_quantile(dof), (stat, dof)
    m = 5000
    assert np.allclose(p[:m], sheen.pdf(a[:m], b[:m], wo[:m], wi[:m]), rtol=1e-9)
    f = sheen.eval_f(weight[:m], a[:m], b[:m], wo[:m], wi[:m])
    assert np.allclose(w[:m], f * (wi[:m, 2] / p[:m])[:, None], rtol=1e-6)
    assert np.allclose(w, weight)                                   # f cos / pdf is the lobe's weight exactly


def test_chi_square_negative_control_catches_a_mirrored_lobe():
    """Sampling the lobe mirrored (b -> -b: forward scattering where Cycles' is backward) fails the chi-square."""
    mu, r, n = 0.3, 0.5, 300_000
    keys = rng.path_keys(7, np.arange(n), np.zeros(n, np.uint64))
    a, b, A = _params(mu, r, n)
    wi, _, _ = sheen.sample(A[:, None] * np.ones((1, 3)), a, -b, _wo(mu, n), rng.uniform2(keys, 1))
    stat, dof = chi2_directions(wi, lambda v: sheen.pdf(*_params(mu, r, len(v))[:2], _wo(mu, len(v)), v),
                                n_theta=21, n_phi=41, theta_max=np.pi / 2)
    assert stat > chi2_quantile(dof), (stat, dof)


def test_lobe_turns_with_the_azimuth_of_wo():
    n = 1000
    u = rng.uniform2(rng.path_keys(3, np.arange(n), np.zeros(n, np.uint64)), 0)
    a, b, A = _params(0.4, 0.5, n)
    wi, _, p = sheen.sample(np.ones((n, 3)), a, b, _wo(0.4, n), u)
    phi = 1.1
    rot = np.array([[np.cos(phi), -np.sin(phi), 0], [np.sin(phi), np.cos(phi), 0], [0, 0, 1]])
    wi2, _, p2 = sheen.sample(np.ones((n, 3)), a, b, _wo(0.4, n, phi), u)
    assert np.allclose(wi2, wi @ rot.T) and np.allclose(p2, p)
    assert np.allclose(sheen.pdf(a, b, _wo(0.4, n, phi), wi @ rot.T), p)


def test_finite_at_the_extremes():
    """cos θo and cos θi -> 0 (and exactly 0, and 1e-300), roughness 0 and 1, NaN roughness: finite, >= 0."""
    mus = np.array([0.0, 1e-300, 1e-8, 1e-4, 0.5, 1.0])
    rs = np.array([0.0, 1e-3, 0.5, 1.0, np.nan])
    mu, r = np.repeat(mus, len(rs)), np.tile(rs, len(mus))
    n = len(mu)
    a, b, A = sheen.lookup(mu, r)
    assert np.all(np.isfinite(a) & np.isfinite(b) & np.isfinite(A)) and np.all(A >= 0) and np.all(a > 0)
    wo = np.stack([np.sqrt(1 - mu * mu), np.zeros(n), mu], 1)
    for cos_i in (0.0, 1e-300, 1e-8, 1e-4, 1.0):
        wi = np.tile([-np.sqrt(1 - cos_i ** 2), 0.0, cos_i], (n, 1))
        f = sheen.eval_f(A[:, None] * np.ones((1, 3)), a, b, wo, wi)
        p = sheen.pdf(a, b, wo, wi)
        assert np.all(np.isfinite(f) & (f >= 0)) and np.all(np.isfinite(p) & (p >= 0)), cos_i
    for u in (0.0, 2.0 ** -24, 1.0 - 2.0 ** -24):
        wi, w, p = sheen.sample(np.ones((n, 3)), a, b, wo, np.full((n, 2), u))
        assert np.all(np.isfinite(wi) & np.isfinite(w[:, :1]) & np.isfinite(p[:, None]))


# --- the layer on the Principled BSDF ------------------------------------------------------------------------------

def _mat(base=1.0, sheen_w=1.0, r=0.5, **kw):
    return Materials(albedo=[[base] * 3], emission=[[0, 0, 0]], sheen=[[sheen_w] * 3], sheen_roughness=[r], **kw)


def _record(mat, n, mu):
    return principled.prepare(mat, np.zeros(n, np.int64), np.tile([0.0, 0.0, 1.0], (n, 1)), _wo(mu, n),
                              np.ones(n, bool), principled.active_lobes(mat))


def _sampled_albedo(mat, mu, n=200_000, seed=5):
    keys = rng.path_keys(seed, np.arange(n), np.zeros(n, np.uint64))
    _, weight, _, _ = principled.sample(_record(mat, n, mu), rng.uniform(keys, 0), rng.uniform2(keys, 1))
    return weight[:, 1].mean(), weight[:, 1].std() / np.sqrt(n)


@pytest.mark.parametrize("r", (0.3, 1.0))
def test_sheen_over_a_white_base_conserves_energy(r):
    """What the sheen reflects it takes from the base: a white sheen over a white base reflects 1 exactly;
    over a black base, its albedo A. Both by importance sampling through principled.sample."""
    for mu in (1.0, 0.5, 0.1):
        A = sheen.albedo(np.array([mu]), np.array([r]))[0]
        mean, se = _sampled_albedo(_mat(1.0, 1.0, r), mu)
        assert abs(mean - 1.0) < 2e-3 + 4 * se, (mu, mean, se)
        mean, se = _sampled_albedo(_mat(0.0, 1.0, r), mu)
        assert abs(mean - A) < 2e-3 + 4 * se, (mu, A, mean, se)


def test_layering_negative_control(monkeypatch):
    """Without the base's attenuation (1 - A) the white stack reflects 1 + A: the test above would see it."""
    from engine_core.bsdfs import layering
    monkeypatch.setattr(layering, "below_layer", lambda albedo: np.ones((len(albedo), 1)))
    mean, _ = _sampled_albedo(_mat(1.0, 1.0, 1.0), 0.1)
    assert mean > 1.1, mean


def test_sheen_sits_over_the_coat():
    """Cycles' order: sheen, then coat, then the base. The coat's weight is scaled by 1 - A_sheen; the coat's own
    layering of what lies below it is not changed by the sheen (its albedo over its own weight)."""
    mu = 0.4
    common = dict(coat=[[1, 1, 1]], coat_alpha=[0.01], coat_eta=[1.5], coat_multiscatter=[1.0])
    with_sheen = _record(_mat(0.5, 1.0, 0.8, **common), 4, mu)
    without = _record(Materials(albedo=[[0.5] * 3], emission=[[0, 0, 0]], **common), 4, mu)
    k = 1.0 - sheen.albedo(np.full(4, mu), np.full(4, 0.8))[:, None]
    assert np.allclose(with_sheen.coat, without.coat * k)
    assert np.allclose(with_sheen.diffuse, without.diffuse * k)


def test_principled_sampling_with_sheen_chi_square_and_weights():
    """Sheen mixed with a diffuse base and a specular layer: one-sample MIS across the lobes keeps pdf == evaluate's
    pdf and weight == f |cos| / pdf, and the directions follow that pdf."""
    n, mu = 300_000, 0.3
    mat = _mat(0.4, 0.9, 0.4, specular_tint=[[1, 1, 1]], specular_alpha=[0.2], specular_eta=[1.5],
               specular_multiscatter=[1.0])
    keys = rng.path_keys(17, np.arange(n), np.zeros(n, np.uint64))
    rec = _record(mat, n, mu)
    assert principled.SHEEN in rec.active and rec.p[:, principled.SHEEN].min() > 0
    wi, weight, pdf, _ = principled.sample(rec, rng.uniform(keys, 0), rng.uniform2(keys, 1))
    kept = pdf > 0
    stat, dof = chi2_directions(wi[kept], lambda w: principled.evaluate(_record(mat, len(w), mu), w)[1],
                                n_theta=24, n_phi=48, normalise=True, theta_peaks=(np.arccos(mu), _peak(mu, 0.4)))
    assert stat < chi2_quantile(dof), (stat, dof)
    m = 4000
    f, pdf_eval = principled.evaluate(_record(mat, m, mu), wi[:m])
    ok = pdf[:m] > 0
    assert np.allclose(pdf_eval[ok], pdf[:m][ok], rtol=1e-6)
    assert np.allclose(weight[:m][ok], f[ok] * np.abs(wi[:m, 2])[ok, None] / pdf[:m][ok, None], rtol=1e-6)


def test_no_sheen_no_lobe():
    """A material without sheen leaves the lobe out of the scene (pruning): nothing of it is computed."""
    mat = Materials(albedo=[[0.5] * 3], emission=[[0, 0, 0]], coat=[[1, 1, 1]])
    assert principled.SHEEN not in principled.active_lobes(mat)
    rec = _record(mat, 3, 0.5)
    assert rec.sheen is None and np.all(rec.p[:, principled.SHEEN] == 0)
