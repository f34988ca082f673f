"""Rough and smooth dielectric (TESTING.md B and C): sampling against pdf, normalisation, furnace, reciprocity,
the smooth limit and the numerical extremes (grazing, denormal, alpha 0, eta 1, eta 1e3, total internal reflection).

Statistical tests use fixed rng keys and the Šidák level chi2.ALPHA; each has a negative control that must fail.
"""
import numpy as np
import pytest

from chi2 import chi2_directions, chi2_quantile, sphere_integral, z_quantile
from engine_core.bsdfs import dielectric as di, fresnel, microfacet as mf
from engine_core.sampling import rng

N_CHI2 = 1_000_000
PHI_O = 0.7
GLASS = 1.5
# (eta, alpha, cos theta_o); wo_z < 0 is inside. TIR: inside glass at 60 degrees, and eta = 1/1.5 seen from
# outside at 72.5 and 45.6 degrees (critical angle 41.8 degrees).
CONFIGS = [(GLASS, 0.1, 1.0), (GLASS, 0.1, -0.5), (GLASS, 0.5, 0.7), (GLASS, 0.5, 0.05),
           (1 / GLASS, 0.1, 0.3), (1 / GLASS, 0.1, 0.7), (1 / GLASS, 0.5, 1.0), (1 / GLASS, 0.5, -0.5)]


def _samples(n, seed):
    keys = rng.path_keys(seed, np.arange(n), np.zeros(n, np.uint64))
    return rng.uniform(keys, 0), rng.uniform2(keys, 1)


def _dir(c, phi=PHI_O):
    s = np.sqrt(max(0.0, 1.0 - c * c))
    return np.array([s * np.cos(phi), s * np.sin(phi), c])


def _rows(v, n):
    return np.broadcast_to(np.asarray(v, np.float64), (n,) + np.shape(v)).copy()


def _random_dirs(n, seed):
    d = np.random.default_rng(seed).normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _index(eta, w):
    """Absolute IOR on w's side when the outside is 1: 1 for w_z > 0, eta for w_z < 0."""
    return np.where(w[:, 2] > 0, 1.0, eta)


def _pdf_fn(alpha, eta, w):
    return lambda x: di.pdf(_rows(alpha, len(x)), _rows(eta, len(x)), _rows(w, len(x)), x)


def _peaks(eta, c):
    """Where the pdf is sharp, for the quadrature: theta of the mirror and of the (macro-surface) refracted
    direction, theta of the circle wi_z = -wo_z / etap refracted by horizontal microfacets (wm_z = 0, where D is
    not 0), beyond which the transmission pdf drops to 0; and the lobes' common phi."""
    etap = eta if c > 0 else 1 / eta
    s_t = min(1.0, np.sqrt(1 - c * c) / etap)
    thetas = [np.arccos(c), np.pi - np.arcsin(s_t) if c > 0 else np.arcsin(s_t)]
    if abs(c / etap) < 1:
        thetas.append(np.arccos(-c / etap))
    return thetas, [PHI_O + np.pi]


def _sample(alpha, eta, c, seed, n=N_CHI2):
    w = _dir(c)
    return w, di.sample(_rows(alpha, n), _rows(eta, n), _rows(w, n), *_samples(n, seed))


def _lost_fraction(alpha, eta, w):
    """D_wo-measure of the visible normals whose chosen event leaves on the wrong side, by quadrature over wm."""
    s = 1.0 if w[2] >= 0 else -1.0
    etap = eta if s > 0 else 1 / eta

    def lost(m):
        wo = _rows(w * s, len(m))
        e = np.full(len(m), etap)
        F = fresnel.fresnel_dielectric(np.sum(wo * m, axis=1), e)
        wt, ok = fresnel.refract(wo, m, e)
        lost_r = fresnel.reflect(wo, m)[:, 2] <= 0
        lost_t = ~ok | (wt[:, 2] >= 0)
        return mf.vndf_pdf(_rows(alpha, len(m)), wo, m) * (F * lost_r + (1 - F) * lost_t)
    return sphere_integral(lost, [0.0])


# ---------------------------------------------------------------- rough dielectric: sampling against pdf

@pytest.mark.parametrize("eta, alpha, c", CONFIGS)
def test_rough_dielectric_chi_square(eta, alpha, c):
    w, (wi, weight, pdf, delta) = _sample(alpha, eta, c, seed=1000)
    ok = pdf > 0
    assert np.all(weight[~ok] == 0) and not np.any(delta)
    stat, dof = chi2_directions(wi[ok], _pdf_fn(alpha, eta, w), 41, 81, n_quad=4, normalise=True,
                                theta_peaks=_peaks(eta, c)[0], phi_peaks=_peaks(eta, c)[1])
    assert stat < chi2_quantile(dof), (stat, dof)


def test_rough_dielectric_chi_square_rejects_wrong_eta():
    # negative control: samples of glass (1.5) against the pdf of eta 1.4
    eta, alpha, c = GLASS, 0.1, 0.7
    w, (wi, _, pdf, _) = _sample(alpha, eta, c, seed=1001)
    stat, dof = chi2_directions(wi[pdf > 0], _pdf_fn(alpha, 1.4, w), 41, 81, n_quad=4, normalise=True,
                                theta_peaks=_peaks(eta, c)[0], phi_peaks=_peaks(eta, c)[1])
    assert stat > chi2_quantile(dof)


@pytest.mark.parametrize("eta, alpha, c", CONFIGS)
def test_rough_dielectric_pdf_integrates_to_one_minus_lost(eta, alpha, c):
    w = _dir(c)
    total = sphere_integral(_pdf_fn(alpha, eta, w), *_peaks(eta, c))
    lost = _lost_fraction(alpha, eta, w)
    assert abs(total + lost - 1) < 2e-3, (total, lost)
    # negative control: the refraction Jacobian without its etap² factor is not normalised
    s, etap = (1.0, eta) if c > 0 else (-1.0, 1 / eta)
    broken = lambda x: _pdf_fn(alpha, eta, w)(x) * np.where(x[:, 2] * c < 0, 1 / etap ** 2, 1.0)
    assert abs(sphere_integral(broken, *_peaks(eta, c)) + lost - 1) > 1e-2


def test_rough_dielectric_sampled_pdf_and_weight_are_consistent():
    n = 40000
    gen = np.random.default_rng(21)
    alpha = gen.choice([1e-3, 0.05, 0.3, 1.0], n)
    eta = gen.choice([GLASS, 1 / GLASS, 1.33, 2.4, 1.01], n)
    wo = _random_dirs(n, 22)
    wi, weight, pdf, delta = di.sample(alpha, eta, wo, *_samples(n, 1100))
    ok = pdf > 0
    assert ok.mean() > 0.9 and not np.any(delta)
    assert np.allclose(di.pdf(alpha, eta, wo, wi)[ok], pdf[ok], rtol=1e-6, atol=0)
    f = di.eval_f(alpha, eta, wo, wi)
    assert np.allclose(weight[ok], f[ok] * np.abs(wi[ok, 2:3]) / pdf[ok, None], rtol=1e-4, atol=0)
    assert np.all(weight[~ok] == 0)
    assert np.allclose(np.linalg.norm(wi, axis=1), 1, atol=1e-12)
    # both events occur on both sides, and transmission weights carry 1 / etap² (radiance)
    refl = wi[:, 2] * wo[:, 2] > 0
    for side in (wo[:, 2] > 0, wo[:, 2] < 0):
        assert np.any(ok & refl & side) and np.any(ok & ~refl & side)
    etap = np.where(wo[:, 2] > 0, eta, 1 / eta)
    t = ok & ~refl
    assert np.allclose(weight[t, 0] * etap[t] ** 2, mf.g2_over_g1(alpha[t], wo[t], wi[t]), rtol=1e-9)


# ---------------------------------------------------------------- rough dielectric: furnace and reciprocity

# Energy albedo of the rough dielectric (flux form: transmitted weights times etap²), measured by importance
# sampling (1e5 samples, sigma <= 1.6e-3). The loss is single-scattering masking plus wrong-side events. Mirror
# symmetry holds: glass seen from outside at cos 0.5 equals eta 1/1.5 seen from inside at cos -0.5.
#   eta      alpha  cos 1   cos 0.5  cos 0.1  cos -0.5  cos -1e-4
ALBEDO_TABLE = {
    (GLASS, 0.1): (0.9988, 0.9921, 0.9228, 0.9632, 0.9469),
    (GLASS, 0.5): (0.9673, 0.8926, 0.8527, 0.6595, 0.7562),
    (GLASS, 1.0): (0.8938, 0.7419, 0.7408, 0.5133, 0.5954),
    (1 / GLASS, 0.1): (0.9891, 0.9634, 0.8637, 0.9921, 0.9996),
    (1 / GLASS, 0.5): (0.7541, 0.6604, 0.6897, 0.8929, 0.9988),
    (1 / GLASS, 1.0): (0.4174, 0.5129, 0.5118, 0.7421, 0.9977),
}
ALBEDO_COS = (1.0, 0.5, 0.1, -0.5, -1e-4)


def _energy(eta, w, wi, weight):
    n = len(wi)
    return weight[:, 0] / di.radiance_scale(_rows(eta, n), _rows(w, n), wi)


@pytest.mark.parametrize("eta, alpha", sorted(ALBEDO_TABLE))
def test_rough_dielectric_albedo_at_most_one(eta, alpha):
    n = 100_000
    for c, table in zip(ALBEDO_COS, ALBEDO_TABLE[(eta, alpha)]):
        w, (wi, weight, _, _) = _sample(alpha, eta, c, seed=1200, n=n)
        energy = _energy(eta, w, wi, weight)
        assert np.all(energy <= 1 + 1e-12)
        mc, sigma = energy.mean(), energy.std() / np.sqrt(n)
        assert abs(mc - table) < z_quantile() * sigma + 1e-4, (c, mc, table)


@pytest.mark.parametrize("eta, alpha, c", [(GLASS, 0.5, 0.5), (GLASS, 1.0, 0.1), (1 / GLASS, 0.1, -0.5)])
def test_rough_dielectric_albedo_by_quadrature(eta, alpha, c):
    # the same albedo as an integral of f |cos| over the sphere: ties eval_f to the sampler's weights
    w = _dir(c)
    quad = sphere_integral(lambda x: di.eval_f(_rows(alpha, len(x)), _rows(eta, len(x)), _rows(w, len(x)), x)
                           [:, 0] * np.abs(x[:, 2]) / di.radiance_scale(_rows(eta, len(x)), _rows(w, len(x)), x),
                           *_peaks(eta, c))
    n = 100_000
    _, (wi, weight, _, _) = _sample(alpha, eta, c, seed=1201, n=n)
    energy = _energy(eta, w, wi, weight)
    mc, sigma = energy.mean(), energy.std() / np.sqrt(n)
    assert abs(quad - mc) < z_quantile() * sigma + 2e-3, (quad, mc, sigma)
    # negative control: the BTDF without its 1 / etap² radiance factor breaks the agreement
    unscaled = sphere_integral(lambda x: di.eval_f(_rows(alpha, len(x)), _rows(eta, len(x)), _rows(w, len(x)), x)
                               [:, 0] * np.abs(x[:, 2]), *_peaks(eta, c))
    assert abs(unscaled - mc) > 2e-2


def test_dielectric_reciprocity():
    n = 20000
    gen = np.random.default_rng(31)
    alpha, eta = gen.uniform(0.01, 1, n), gen.choice([GLASS, 1 / GLASS, 1.33, 2.4], n)
    wo, wi = _random_dirs(n, 32), _random_dirs(n, 33)
    f_oi, f_io = di.eval_f(alpha, eta, wo, wi)[:, 0], di.eval_f(alpha, eta, wi, wo)[:, 0]
    n_o, n_i = _index(eta, wo), _index(eta, wi)
    assert np.all(f_oi >= 0)
    assert np.allclose(f_oi / n_o ** 2, f_io / n_i ** 2, rtol=1e-6, atol=0)      # 1 - F rounds near TIR
    transmit = wo[:, 2] * wi[:, 2] < 0
    assert np.count_nonzero(f_oi[transmit] > 0) > n // 10 and np.count_nonzero(f_oi[~transmit] > 0) > n // 10
    assert np.allclose(f_oi[~transmit], f_io[~transmit], rtol=1e-9, atol=0)          # reflection: plain symmetry
    # negative control: the radiance BTDF itself is not symmetric; the eta² form is needed
    assert not np.allclose(f_oi[transmit], f_io[transmit], rtol=1e-3)


# ---------------------------------------------------------------- smooth dielectric (delta)

def test_smooth_dielectric_directions_and_energy():
    n = 4000
    gen = np.random.default_rng(41)
    eta = gen.choice([GLASS, 1 / GLASS, 1.33, 2.4, 1e3, 1e-3], n)
    wo = _random_dirs(n, 42)
    wi, weight, pdf, delta = di.sample(np.zeros(n), eta, wo, *_samples(n, 1300))
    assert np.all(delta) and np.all(pdf == 0)
    assert np.all(di.eval_f(np.zeros(n), eta, wo, wi) == 0) and np.all(di.pdf(np.zeros(n), eta, wo, wi) == 0)
    # R + T = 1: every sample carries energy exactly 1 (reflection 1, transmission 1/etap² in radiance)
    assert np.allclose(weight[:, 0] / di.radiance_scale(eta, wo, wi), 1.0, rtol=1e-12, atol=0)
    refl = wi[:, 2] * wo[:, 2] > 0
    assert np.allclose(wi[refl], wo[refl] * [-1, -1, 1], atol=1e-15)
    t = ~refl
    sin = lambda v: np.hypot(v[:, 0], v[:, 1])
    assert np.allclose(_index(eta[t], wo[t]) * sin(wo[t]), _index(eta[t], wi[t]) * sin(wi[t]), rtol=1e-9)  # Snell
    assert np.allclose(wo[t, 0] * wi[t, 1] - wo[t, 1] * wi[t, 0], 0, atol=1e-12)                     # plane of incidence
    assert np.all(np.sum(wo[t, :2] * wi[t, :2], axis=1) <= 0)


@pytest.mark.parametrize("eta", [GLASS, 1 / GLASS])
def test_smooth_dielectric_lobe_choice_is_binomial_in_fresnel(eta):
    n = 100_000
    z = z_quantile()
    for c in (1.0, 0.5, 0.1, 0.01, -1.0, -0.8):
        w, (wi, _, _, _) = _sample(0.0, eta, c, seed=1400, n=n)
        k = np.count_nonzero(wi[:, 2] * c > 0)
        F = fresnel.fresnel_dielectric(np.array([c]), np.array([eta]))[0]
        assert abs(k - n * F) <= z * np.sqrt(n * F * (1 - F)) + 1e-9, (c, k / n, F)
        if c == 0.5:
            # negative control: Schlick's approximation of F is rejected at 60 degrees
            F_s = fresnel.fresnel_schlick(np.full((1, 3), fresnel.f0_from_eta(eta)), np.array([c]))[0, 0]
            assert abs(k - n * F_s) > z * np.sqrt(n * F_s * (1 - F_s))


def test_total_internal_reflection():
    n = 1000
    for alpha in (0.0, 0.1, 0.5):
        for eta, c in ((GLASS, -0.5), (GLASS, -1e-4), (1 / GLASS, 0.3), (1e3, -0.9)):
            w, (wi, weight, pdf, delta) = _sample(alpha, eta, c, seed=1500, n=n)
            if alpha == 0.0:
                assert np.all(wi[:, 2] * c > 0) and np.all(weight == 1.0)          # the smooth limit: exact TIR
            energy = weight[:, 0] / di.radiance_scale(_rows(eta, n), _rows(w, n), wi)
            assert np.all(np.isfinite(weight)) and np.all(weight >= 0) and np.all(energy <= 1)
    # a smooth interface reflects everything beyond the critical angle
    c = -np.cos(np.arcsin(1 / GLASS) + 1e-9)
    assert fresnel.fresnel_dielectric(np.array([c]), np.array([GLASS]))[0] == 1.0


def test_rough_dielectric_is_continuous_to_smooth():
    n = 50_000
    g = lambda w: 1 + 0.5 * w[:, 0] - 0.3 * w[:, 1] + 0.8 * w[:, 2] ** 2 + 0.4 * w[:, 2]
    for eta, c in ((GLASS, 1.0), (GLASS, 0.6), (GLASS, -0.9), (1 / GLASS, 0.8), (1 / GLASS, -0.7)):
        def estimate(alpha, seed):
            w, (wi, weight, _, _) = _sample(alpha, eta, c, seed=seed, n=n)
            same = wi[:, 2] * c > 0
            return np.array([np.mean(weight[:, 0] * g(wi) * same), np.mean(weight[:, 0] * g(wi) * ~same)])
        smooth, rough = estimate(0.0, 1600), estimate(1e-3, 1600)
        # same u_lobe stream: the lobe choices agree except where F(wo.wm) and F(wo.n) straddle u_lobe
        assert np.allclose(rough, smooth, rtol=2e-3, atol=2e-4), (eta, c, rough, smooth)
        # negative control: alpha = 0.05 is visibly different
        assert not np.allclose(estimate(0.05, 1600), smooth, rtol=2e-3, atol=2e-4)


# ---------------------------------------------------------------- extremes

def test_index_matched_interface_is_invisible():
    n = 2000
    wo = _random_dirs(n, 51)
    wo[:10, 2] = [1e-4, -1e-4, 1e-310, -1e-310, 5e-324, 0.0, 1.0, -1.0, 0.3, -0.3]
    for alpha in (0.0, 1e-3, 0.3, 1.0):
        for eta in (1.0, 1.0 + 1e-6, 1.0 - 1e-6):
            wi, weight, pdf, delta = di.sample(np.full(n, alpha), np.full(n, eta), wo, *_samples(n, 1700))
            assert np.array_equal(wi, -wo) and np.all(delta) and np.all(pdf == 0)
            etap = np.where(wo[:, 2] >= 0, eta, 1 / eta)
            assert np.allclose(weight[:, 0], 1 / etap ** 2, rtol=1e-15) and (eta != 1.0 or np.all(weight == 1.0))


EXTREME_COS = (1.0, 0.5, 1e-4, 1e-310, 5e-324, 0.0, -5e-324, -1e-310, -1e-4, -0.5, -1.0)
EXTREME_ALPHA = (0.0, 1e-7, mf.ALPHA_DELTA, 1e-3, 0.3, 1.0)
EXTREME_ETA = (1.0, 1.0 + 1e-6, 1.0 + 2e-4, GLASS, 1 / GLASS, 1e3, 1e-3)
EXTREME_U = (0.0, 2.0 ** -24, 0.5, 1 - 2.0 ** -24)


def test_dielectric_extremes_stay_finite_and_conserve_energy():
    c, a, e, ul, u0, u1 = (x.ravel() for x in np.meshgrid(EXTREME_COS, EXTREME_ALPHA, EXTREME_ETA,
                                                           (0.0, 0.5, 1 - 2.0 ** -24), EXTREME_U, EXTREME_U,
                                                           indexing="ij"))
    s = np.sqrt(np.maximum(0, 1 - c * c))
    wo = np.stack([s * np.cos(PHI_O), s * np.sin(PHI_O), c], -1)
    u = np.stack([u0, u1], -1).astype(np.float32)
    with np.errstate(divide="raise", invalid="raise", over="raise"):
        wi, weight, pdf, delta = di.sample(a, e, wo, ul.astype(np.float32), u)
        energy = weight[:, 0] / di.radiance_scale(e, wo, wi)
        f, p = di.eval_f(a, e, wo, wi), di.pdf(a, e, wo, wi)
        wi_g = wo[::-1] * [1, -1, 1]                                       # grazing and denormal wi too
        f_g, p_g = di.eval_f(a, e, wo, wi_g), di.pdf(a, e, wo, wi_g)
    for x in (wi, weight, pdf, energy, f, p, f_g, p_g):
        assert np.all(np.isfinite(x))
    for x in (weight, pdf, energy, f, p, f_g, p_g):
        assert np.all(x >= 0)
    assert np.allclose(np.linalg.norm(wi, axis=1), 1, atol=1e-12)
    assert np.all(energy <= 1 + 1e-12)
    assert np.allclose(energy[delta], 1.0, rtol=1e-12)                 # smooth: R + T = 1 at every extreme
    assert np.array_equal(delta, di.is_delta(a, e))


def test_huge_index_of_refraction():
    n = 100_000
    w, (wi, weight, _, delta) = _sample(0.0, 1e3, 1.0, seed=1800, n=n)
    F = fresnel.f0_from_eta(np.array([1e3]))[0]                     # 0.996
    refl = wi[:, 2] > 0
    assert abs(refl.mean() - F) < z_quantile() * np.sqrt(F * (1 - F) / n)
    assert np.allclose(weight[~refl], 1e-6, rtol=1e-12)                 # radiance entering: 1 / eta²
    assert np.allclose(wi[~refl], [0, 0, -1], atol=1e-12)
