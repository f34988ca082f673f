"""GGX microfacet pieces, Fresnel, and the GGX conductor lobe (TESTING.md B and C).

Statistical tests use fixed rng keys and the Šidák level chi2.ALPHA; each has a negative control that must fail.
"""
import numpy as np
import pytest

from chi2 import chi2_directions, chi2_quantile, sphere_integral, z_quantile
from engine_core.bsdfs import conductor, fresnel, microfacet as mf
from engine_core.sampling import rng

N_CHI2 = 1_000_000
ALPHAS = (0.05, 0.3, 1.0)
COSINES = (1.0, np.cos(np.pi / 4), 0.05)     # normal, 45 degrees, grazing
PHI_O = 0.7                                  # wo's azimuth: keeps the lobe off the grid's phi = 0 seam
HEMI = np.pi / 2


def _samples(n, seed):
    keys = rng.path_keys(seed, np.arange(n), np.zeros(n, np.uint64))
    return rng.uniform(keys, 0), rng.uniform2(keys, 1)


def _dir(cos_theta, phi=PHI_O):
    s = np.sqrt(max(0.0, 1.0 - cos_theta * cos_theta))
    return np.array([s * np.cos(phi), s * np.sin(phi), cos_theta])


def _rows(v, n):
    return np.broadcast_to(np.asarray(v, np.float64), (n,) + np.shape(v)).copy()


def _random_dirs(n, seed, upper=True):
    d = np.random.default_rng(seed).normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    if upper:
        d[:, 2] = np.abs(d[:, 2])
    return d


def _cond_pdf(alpha, w):
    return lambda x: conductor.pdf(_rows(alpha, len(x)), _rows(w, len(x)), x)


def _peaks(c):
    return [np.arccos(c)], [PHI_O + np.pi]


# ---------------------------------------------------------------- Fresnel

def _fresnel_walter(c, eta):
    """Walter et al. 2007 eq. 22, an independent form of the exact unpolarised dielectric Fresnel term."""
    g2 = eta * eta - 1 + c * c
    g = np.sqrt(np.maximum(g2, 0))
    a = (g - c) ** 2 / (g + c) ** 2
    b = (c * (g + c) - 1) ** 2 / (c * (g - c) + 1) ** 2
    return np.where(g2 > 0, 0.5 * a * (1 + b), 1.0)


def test_fresnel_dielectric_matches_independent_form_and_limits():
    c = np.linspace(1e-3, 1, 500)
    for eta in (1.5, 1 / 1.5, 1.33, 2.4, 1e3):
        e = np.full_like(c, eta)
        assert np.allclose(fresnel.fresnel_dielectric(c, e), _fresnel_walter(c, e), rtol=1e-10, atol=1e-14)
        # from inside (cos < 0) the interface has index 1/eta
        assert np.allclose(fresnel.fresnel_dielectric(-c, e), _fresnel_walter(c, 1 / e), rtol=1e-10, atol=1e-14)
    e = np.full(3, 1.5)
    assert np.allclose(fresnel.fresnel_dielectric(np.ones(3), e), fresnel.f0_from_eta(e))        # 0.04
    assert np.all(fresnel.fresnel_dielectric(np.zeros(3), e) == 1.0)                             # grazing
    assert np.all(fresnel.fresnel_dielectric(np.full(3, -0.5), e) == 1.0)                        # TIR at 60 deg
    assert np.all(fresnel.fresnel_dielectric(np.array([1.0, 0.3, 1e-4]), np.ones(3)) == 0.0)     # index matched


def test_fresnel_schlick_limits():
    F0 = np.array([[0.9, 0.6, 0.1]] * 4)
    cos = np.array([1.0, 0.0, -0.5, 0.5])
    F = fresnel.fresnel_schlick(F0, cos)
    assert np.allclose(F[0], F0[0]) and np.allclose(F[1:3], 1.0)
    assert np.allclose(F[3], F0[3] + (1 - F0[3]) / 32)
    assert np.all(fresnel.fresnel_schlick(np.ones((50, 3)), np.linspace(-1, 1, 50)) == 1.0)


# ---------------------------------------------------------------- GGX distribution and masking

@pytest.mark.parametrize("alpha", [1e-3, 0.05, 0.3, 1.0])
def test_ggx_d_projected_area_is_one(alpha):
    # the integral of D(wm) cos(theta_m) over the hemisphere is 1 for every alpha
    val = sphere_integral(lambda m: mf.ggx_d(_rows(alpha, len(m)), m) * np.maximum(m[:, 2], 0), [0.0])
    assert abs(val - 1) < 2e-3, val


@pytest.mark.parametrize("alpha", ALPHAS)
def test_vndf_pdf_is_normalised(alpha):
    for c in COSINES + (1e-4,):
        w = _dir(c)
        val = sphere_integral(lambda m: mf.vndf_pdf(_rows(alpha, len(m)), _rows(w, len(m)), m), [0.0])
        assert abs(val - 1) < 2e-3, (c, val)


def test_smith_closed_forms():
    w = _random_dirs(2000, 1)
    a = np.random.default_rng(2).uniform(1e-3, 1, 2000)
    tan2 = (1 - w[:, 2] ** 2) / w[:, 2] ** 2
    lam = (np.sqrt(1 + a * a * tan2) - 1) / 2
    assert np.allclose(mf.smith_lambda(a, w), lam, rtol=1e-9)
    assert np.allclose(mf.smith_g1(a, w), 1 / (1 + lam), rtol=1e-9)
    wi = _random_dirs(2000, 3)
    lam_i = (np.sqrt(1 + a * a * (1 - wi[:, 2] ** 2) / wi[:, 2] ** 2) - 1) / 2
    g2 = mf.smith_g2(a, w, wi)
    assert np.allclose(g2, 1 / (1 + lam + lam_i), rtol=1e-9)
    assert np.allclose(g2, mf.smith_g2(a, wi, w))
    assert np.all(g2 <= np.minimum(mf.smith_g1(a, w), mf.smith_g1(a, wi)) + 1e-15)
    assert np.allclose(mf.g2_over_g1(a, w, wi), g2 / mf.smith_g1(a, w), rtol=1e-9)
    # alpha = 1: G1 = 2 cos / (1 + cos)
    assert np.allclose(mf.smith_g1(np.ones(2000), w), 2 * w[:, 2] / (1 + w[:, 2]), rtol=1e-12)


@pytest.mark.parametrize("alpha", ALPHAS)
@pytest.mark.parametrize("c", COSINES)
def test_vndf_sampling_chi_square(alpha, c):
    w = _dir(c)
    _, u = _samples(N_CHI2, seed=100)
    wm = mf.sample_vndf(_rows(alpha, N_CHI2), _rows(w, N_CHI2), u)
    stat, dof = chi2_directions(wm, lambda m: mf.vndf_pdf(_rows(alpha, len(m)), _rows(w, len(m)), m),
                                25, 51, theta_max=HEMI, n_quad=4, theta_peaks=[0.0])
    assert stat < chi2_quantile(dof), (stat, dof)


def test_vndf_chi_square_rejects_plain_d_cos_sampling():
    # negative control: normals drawn from D cos (all normals, not the visible ones) are not distributed as D_wo
    alpha, w = 0.3, _dir(np.cos(np.pi / 4))
    _, u = _samples(N_CHI2, seed=101)
    wm = mf.sample_vndf(_rows(alpha, N_CHI2), _rows([0.0, 0.0, 1.0], N_CHI2), u)     # = D cos for wo = z
    stat, dof = chi2_directions(wm, lambda m: mf.vndf_pdf(_rows(alpha, len(m)), _rows(w, len(m)), m),
                                25, 51, theta_max=HEMI, n_quad=4, theta_peaks=[0.0])
    assert stat > chi2_quantile(dof)


# ---------------------------------------------------------------- conductor: sampling against pdf

def _conductor_samples(alpha, c, seed, n=N_CHI2, F0=1.0):
    u_lobe, u = _samples(n, seed)
    w = _dir(c)
    return w, conductor.sample(_rows(alpha, n), _rows([F0] * 3, n), _rows(w, n), u_lobe, u)


@pytest.mark.parametrize("alpha", ALPHAS)
@pytest.mark.parametrize("c", COSINES)
def test_conductor_sampling_chi_square(alpha, c):
    w, (wi, weight, pdf, delta) = _conductor_samples(alpha, c, seed=200)
    ok = pdf > 0                      # lost samples (reflected below the horizon) carry weight 0
    assert np.all(weight[~ok] == 0) and not np.any(delta)
    stat, dof = chi2_directions(wi[ok], _cond_pdf(alpha, w), 25, 51, theta_max=HEMI, normalise=True, n_quad=4,
                                theta_peaks=_peaks(c)[0], phi_peaks=_peaks(c)[1])
    assert stat < chi2_quantile(dof), (stat, dof)


def test_conductor_chi_square_rejects_five_percent_alpha_error():
    # negative control: samples drawn at alpha 0.3 tested against the pdf of alpha 0.315
    c = np.cos(np.pi / 4)
    w, (wi, _, pdf, _) = _conductor_samples(0.3, c, seed=201)
    stat, dof = chi2_directions(wi[pdf > 0], _cond_pdf(0.315, w), 25, 51, theta_max=HEMI, normalise=True, n_quad=4,
                                theta_peaks=_peaks(c)[0], phi_peaks=_peaks(c)[1])
    assert stat > chi2_quantile(dof)


def _lost_fraction(alpha, w):
    """D_wo-measure of the normals that reflect w below the horizon, by quadrature over wm."""
    def lost(m):
        wo = _rows(w, len(m))
        down = fresnel.reflect(wo, m)[:, 2] <= 0
        return mf.vndf_pdf(_rows(alpha, len(m)), wo, m) * down
    return sphere_integral(lost, [0.0])


@pytest.mark.parametrize("alpha", ALPHAS)
def test_conductor_pdf_integrates_to_one_minus_lost(alpha):
    for c in COSINES:
        w = _dir(c)
        total = sphere_integral(_cond_pdf(alpha, w), *_peaks(c))
        assert abs(total + _lost_fraction(alpha, w) - 1) < 2e-3, (c, total)
        # negative controls: a 1 % scale error (invisible to chi-square, which normalises) and the classic slip
        # of using the pdf of all normals, D(wm) cos(theta_m) / (4 wo.wm), instead of the visible ones
        assert abs(1.01 * total + _lost_fraction(alpha, w) - 1) > 2e-3
        if c < 1 and alpha >= 0.3:        # identical at normal incidence, nearly so for narrow lobes
            wrong = sphere_integral(lambda x: _d_cos_pdf(alpha, w, x), *_peaks(c))
            assert abs(wrong + _lost_fraction(alpha, w) - 1) > 1e-2, (c, wrong)


def _d_cos_pdf(alpha, w, x):
    wo = _rows(w, len(x))
    wm = (wo + x) / np.linalg.norm(wo + x, axis=1, keepdims=True)
    return mf.ggx_d(_rows(alpha, len(x)), wm) * wm[:, 2] / (4 * np.sum(wo * wm, axis=1)) * (x[:, 2] > 0)


def test_conductor_pdf_closed_form_at_alpha_one():
    # at alpha = 1 the reflected direction is uniform on the cap {z >= -cos theta_o}: pdf = 1 / (2 pi (1 + cos))
    wi = _random_dirs(1000, 5)
    for c in (1.0, 0.5, 1e-4):
        p = conductor.pdf(np.ones(1000), _rows(_dir(c), 1000), wi)
        assert np.allclose(p, 1 / (2 * np.pi * (1 + c)), rtol=1e-10)


def test_conductor_sampled_pdf_and_weight_are_consistent():
    n = 20000
    gen = np.random.default_rng(7)
    alpha = gen.choice([1e-3, 0.01, 0.05, 0.3, 1.0], n)
    F0 = gen.uniform(0, 1, (n, 3))
    wo = _random_dirs(n, 8)
    wo[: n // 10, 2] = gen.uniform(1e-4, 1e-2, n // 10)          # many near-grazing rows
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    u_lobe, u = _samples(n, seed=300)
    wi, weight, pdf, delta = conductor.sample(alpha, F0, wo, u_lobe, u)
    ok = pdf > 0
    assert ok.mean() > 0.8 and not np.any(delta)
    assert np.allclose(conductor.pdf(alpha, wo, wi)[ok], pdf[ok], rtol=1e-6, atol=0)
    f = conductor.eval_f(alpha, F0, wo, wi)
    assert np.allclose(weight[ok], f[ok] * wi[ok, 2:3] / pdf[ok, None], rtol=1e-4, atol=0)
    assert np.all(f[~ok] == 0) and np.all(weight[~ok] == 0)
    assert np.allclose(np.linalg.norm(wi, axis=1), 1, atol=1e-12)


# ---------------------------------------------------------------- conductor: furnace, reciprocity, limits

def _albedo_quadrature(alpha, c):
    w = _dir(c)
    return sphere_integral(lambda x: conductor.eval_f(_rows(alpha, len(x)), np.ones((len(x), 3)), _rows(w, len(x)),
                                                      x)[:, 0] * np.maximum(x[:, 2], 0), *_peaks(c))


# Single-scattering albedo of the GGX conductor with F0 = 1, measured by quadrature (rows: alpha, columns:
# cos theta_o = 1, 0.5, 0.1, 1e-4); importance sampling agrees within its standard error. The loss is light that
# would scatter again between microfacets: it peaks at normal incidence (alpha 1: exactly 1 - ln 2 = 0.3069, a
# 69.3 % loss) and vanishes at grazing, where the height-correlated G2 / G1 -> 1 and no visible facet reflects
# downward.
#   alpha 0.05: 0.9973 0.9927 0.9113 0.9995
#   alpha 0.3 : 0.8774 0.8217 0.8888 0.9997
#   alpha 1.0 : 0.3069 0.4507 0.7602 0.9991
ALBEDO_TABLE = {0.05: (0.9973, 0.9927, 0.9113, 0.9995), 0.3: (0.8774, 0.8217, 0.8888, 0.9997),
                1.0: (0.3069, 0.4507, 0.7602, 0.9991)}
FURNACE_COS = (1.0, 0.5, 0.1, 1e-4)


@pytest.mark.parametrize("alpha", sorted(ALBEDO_TABLE))
def test_conductor_furnace_quadrature_and_sampling_agree(alpha):
    n = 200_000
    for c, table in zip(FURNACE_COS, ALBEDO_TABLE[alpha]):
        quad = _albedo_quadrature(alpha, c)
        _, (_, weight, _, _) = _conductor_samples(alpha, c, seed=400, n=n)
        mc, sigma = weight[:, 0].mean(), weight[:, 0].std() / np.sqrt(n)
        assert mc <= 1 and quad <= 1 + 1e-3
        assert abs(mc - quad) < z_quantile() * sigma + 2e-3, (c, mc, quad, sigma)
        assert abs(quad - table) < 2e-3, (c, quad, table)
    if alpha == 1.0:
        assert abs(_albedo_quadrature(1.0, 1.0) - (1 - np.log(2))) < 1e-3


def test_conductor_furnace_tends_to_one_as_alpha_vanishes():
    n = 100_000
    for c in (1.0, 0.5, 0.1):
        prev = 0.0
        for alpha in (0.3, 0.05, 0.01, 1e-3):
            _, (_, weight, _, _) = _conductor_samples(alpha, c, seed=401, n=n)
            albedo = weight[:, 0].mean()
            assert albedo >= prev - 1e-3
            prev = albedo
        assert prev > 0.995, (c, prev)
        _, (_, weight, _, delta) = _conductor_samples(0.0, c, seed=402, n=10)
        assert np.all(delta) and np.all(weight == 1.0)          # the mirror limit reflects everything


def test_conductor_reciprocity():
    n = 5000
    gen = np.random.default_rng(9)
    alpha, F0 = gen.uniform(1e-3, 1, n), gen.uniform(0, 1, (n, 3))
    wo, wi = _random_dirs(n, 10), _random_dirs(n, 11)
    f1, f2 = conductor.eval_f(alpha, F0, wo, wi), conductor.eval_f(alpha, F0, wi, wo)
    assert np.allclose(f1, f2, rtol=1e-10, atol=0) and np.all(f1 >= 0)
    # negative control: G2 replaced by G1(wo) G1(wo) is not reciprocal
    broken = f1[:, 0] / mf.smith_g2(alpha, wo, wi) * mf.smith_g1(alpha, wo) ** 2
    broken_swap = f2[:, 0] / mf.smith_g2(alpha, wi, wo) * mf.smith_g1(alpha, wi) ** 2
    assert not np.allclose(broken, broken_swap, rtol=1e-3)


def test_conductor_is_one_sided():
    wo, wi = _random_dirs(100, 12), _random_dirs(100, 13)
    a, F0 = np.full(100, 0.3), np.ones((100, 3))
    below = wi * np.array([1, 1, -1])
    assert np.all(conductor.eval_f(a, F0, wo, below) == 0) and np.all(conductor.pdf(a, wo, below) == 0)
    assert np.all(conductor.eval_f(a, F0, below, wi) == 0) and np.all(conductor.pdf(a, below, wi) == 0)
    u_lobe, u = _samples(100, seed=500)
    _, weight, pdf, _ = conductor.sample(a, F0, below, u_lobe, u)
    assert np.all(weight == 0) and np.all(pdf == 0)


def test_mirror_limit_is_exact_and_continuous():
    # alpha below ALPHA_DELTA: a delta lobe with the exact mirror direction and weight F(cos theta_o)
    n = 50_000
    F0 = np.array([0.95, 0.64, 0.54])
    g = lambda w: 1 + 0.5 * w[:, 0] - 0.3 * w[:, 1] + 0.8 * w[:, 2] ** 2      # a smooth integrand
    for c in (1.0, 0.7, 0.3):
        w = _dir(c)
        wi0, w0, p0, d0 = conductor.sample(np.zeros(n), _rows(F0, n), _rows(w, n), *_samples(n, 600))
        assert np.all(d0) and np.all(p0 == 0)
        assert np.allclose(wi0, w * [-1, -1, 1], atol=0)
        assert np.allclose(w0, fresnel.fresnel_schlick(F0[None], np.array([c]))[0], rtol=1e-12)
        assert np.all(conductor.eval_f(np.zeros(n), _rows(F0, n), _rows(w, n), wi0) == 0)
        mirror = (w0 * g(wi0)[:, None]).mean(0)
        wi1, w1, _, d1 = conductor.sample(np.full(n, 1e-3), _rows(F0, n), _rows(w, n), *_samples(n, 601))
        rough = (w1 * g(wi1)[:, None]).mean(0)
        assert not np.any(d1)
        assert np.allclose(rough, mirror, rtol=2e-4), (c, rough, mirror)        # measured: <= 5e-5
        # negative control: the test has the power to see alpha = 0.05 (measured: >= 1.6e-3 apart)
        wi2, w2, _, _ = conductor.sample(np.full(n, 0.05), _rows(F0, n), _rows(w, n), *_samples(n, 602))
        assert not np.allclose((w2 * g(wi2)[:, None]).mean(0), mirror, rtol=2e-4)


EXTREME_COS = (1.0, 0.5, 1e-4, 1e-310, 5e-324, 0.0, -1e-4, -0.7)
EXTREME_ALPHA = (0.0, 1e-7, mf.ALPHA_DELTA, 1e-3, 0.3, 1.0)
EXTREME_U = (0.0, 2.0 ** -24, 0.5, 1 - 2.0 ** -24)


def _extreme_grid():
    c, a, u0, u1 = np.meshgrid(EXTREME_COS, EXTREME_ALPHA, EXTREME_U, EXTREME_U, indexing="ij")
    c, a = c.ravel(), a.ravel()
    s = np.sqrt(np.maximum(0, 1 - c * c))
    wo = np.stack([s * np.cos(PHI_O), s * np.sin(PHI_O), c], -1)
    return wo, a, np.stack([u0.ravel(), u1.ravel()], -1).astype(np.float32)


def test_conductor_extremes_stay_finite():
    wo, a, u = _extreme_grid()
    n = len(a)
    F0 = _rows([0.9, 0.5, 0.0], n)
    with np.errstate(divide="raise", invalid="raise", over="raise"):
        wi, weight, pdf, delta = conductor.sample(a, F0, wo, np.zeros(n), u)
        f, p = conductor.eval_f(a, F0, wo, wi), conductor.pdf(a, wo, wi)
        for x in (wi, weight, pdf, f, p):
            assert np.all(np.isfinite(x))
        for x in (weight, pdf, f, p):
            assert np.all(x >= 0)
        assert np.allclose(np.linalg.norm(wi, axis=1), 1, atol=1e-12)
        assert np.all(weight[wo[:, 2] <= 0] == 0) and np.all(weight <= 1)
        assert np.array_equal(delta, a < mf.ALPHA_DELTA)
        # eval and pdf at grazing / denormal wi as well
        wi_g = _extreme_grid()[0][::-1] * [1, -1, 1]
        for x in (conductor.eval_f(a, F0, wo, wi_g), conductor.pdf(a, wo, wi_g)):
            assert np.all(np.isfinite(x)) and np.all(x >= 0)


def test_float32_and_float64_samples_agree():
    u_lobe, u = _samples(1000, 700)
    w = _rows(_dir(0.6), 1000)
    a = np.full(1000, 0.2)
    r32 = conductor.sample(a, np.ones((1000, 3)), w, u_lobe, u)
    r64 = conductor.sample(a, np.ones((1000, 3)), w, u_lobe.astype(np.float64), u.astype(np.float64))
    for x, y in zip(r32, r64):
        assert x.dtype == y.dtype and np.array_equal(x, y)
    assert r32[0].dtype == np.float64
