"""Multiscatter GGX (bsdfs/albedo.py): white rough metal reflects everything, the Principled layering conserves energy.

Each albedo ∫ f cos θi dωi is measured twice, independently of the tables' own integration: by quadrature of
principled.evaluate over the sphere, and by importance sampling (the mean of principled.sample's weights).
"""
import numpy as np
import pytest

from chi2 import chi2_directions, chi2_quantile, sphere_integral
from engine_core import Materials
from engine_core.bsdfs import albedo, principled
from engine_core.sampling import rng

ROUGHNESS = (0.25, 0.5, 0.75, 1.0)
COS_O = (1.0, 0.5, 0.1)


def _metal(roughness, multiscatter, f0=1.0):
    a = roughness * roughness
    return Materials(albedo=[[0, 0, 0]], emission=[[0, 0, 0]], metal_f0=[[f0] * 3], metal_f90=[[1, 1, 1]],
                     metal_alpha=[a], metal_multiscatter=[float(multiscatter)])


def _layered(roughness, multiscatter, base=1.0, eta=1.5):
    """Blender's default material shape: a white dielectric specular layer over a Lambertian base."""
    a = roughness * roughness
    return Materials(albedo=[[base] * 3], emission=[[0, 0, 0]], specular_tint=[[1, 1, 1]], specular_alpha=[a],
                     specular_eta=[eta], specular_multiscatter=[float(multiscatter)])


def _record(mat, n, cos_o):
    wo = np.tile([np.sqrt(1 - cos_o * cos_o), 0.0, cos_o], (n, 1))
    return principled.prepare(mat, np.zeros(n, np.int64), np.tile([0.0, 0.0, 1.0], (n, 1)), wo, np.ones(n, bool),
                              principled.active_lobes(mat))


def _albedo_quadrature(mat, cos_o):
    def f_cos(w):
        f, _ = principled.evaluate(_record(mat, len(w), cos_o), w)
        return f[:, 1] * np.abs(w[:, 2])
    peak = np.arccos(cos_o)                     # the specular peak sits at the mirror direction's polar angle
    return sphere_integral(f_cos, theta_peaks=(peak,), phi_peaks=(np.pi,), n_theta=48, n_phi=48)


def _albedo_sampled(mat, cos_o, n=200_000, seed=5):
    keys = rng.path_keys(seed, np.arange(n), np.zeros(n, np.uint64))
    rec = _record(mat, n, cos_o)
    _, weight, _, _ = principled.sample(rec, rng.uniform(keys, 0), rng.uniform2(keys, 1))
    return weight[:, 1].mean(), weight[:, 1].std() / np.sqrt(n)


@pytest.mark.parametrize("roughness", ROUGHNESS)
def test_white_rough_metal_reflects_everything(roughness):
    for cos_o in COS_O:
        mat = _metal(roughness, multiscatter=True)
        assert _albedo_quadrature(mat, cos_o) == pytest.approx(1.0, abs=0.01), cos_o
        mean, se = _albedo_sampled(mat, cos_o)
        assert abs(mean - 1.0) < 0.01 + 4 * se, (cos_o, mean, se)


def test_single_scattering_loses_energy_negative_control():
    """Without the compensation a white metal at roughness 1 keeps about a third (the issue measured 0.334)."""
    loss = [_albedo_quadrature(_metal(1.0, multiscatter=False), c) for c in COS_O]
    assert max(loss) < 0.8 and min(loss) > 0.25, loss
    assert _albedo_quadrature(_metal(0.5, multiscatter=False), 1.0) < 0.95


def test_table_matches_quadrature_of_the_single_scattering_lobe():
    """The tabulated E(mu, r) is what the single-scattering lobe integrates to (off the grid points too)."""
    for roughness in (0.3, 0.62, 0.9):
        for cos_o in (0.93, 0.41, 0.13):
            direct = _albedo_quadrature(_metal(roughness, multiscatter=False), cos_o)
            table = albedo.ggx_albedo(np.array([cos_o]), np.array([roughness]))[0]
            assert table == pytest.approx(direct, abs=4e-3), (roughness, cos_o)


@pytest.mark.parametrize("roughness", (0.0, 0.25, 0.5, 0.75, 1.0))
def test_layered_white_base_conserves_energy(roughness):
    """A white base under a multiscatter specular layer reflects exactly what arrives: what the layer takes from
    the base it reflects itself (Cycles: adding the layer leaves the brightness unchanged)."""
    for cos_o in COS_O:
        mat = _layered(roughness, multiscatter=True)
        if roughness > 0:
            assert _albedo_quadrature(mat, cos_o) == pytest.approx(1.0, abs=0.01), cos_o
        mean, se = _albedo_sampled(mat, cos_o)
        assert abs(mean - 1.0) < 0.01 + 4 * se, (roughness, cos_o, mean, se)


def test_layered_base_keeps_what_the_layer_does_not_reflect():
    """Base 0.8: albedo = A + 0.8 (1 - A) with A the layer's albedo, above 0.8 and below 1."""
    for roughness in (0.3, 1.0):
        for cos_o in COS_O:
            a = _albedo_quadrature(_layered(roughness, True, base=0.0), cos_o)
            total = _albedo_quadrature(_layered(roughness, True, base=0.8), cos_o)
            assert 0.0 < a < 0.5
            assert total == pytest.approx(a + 0.8 * (1 - a), abs=2e-3), (roughness, cos_o, a, total)


def _check_sampling(mat, cos_o, n, seed):
    """Chi-square of principled.sample's directions against evaluate's pdf (graded at the specular peak), and on
    the first 4000 rows pdf == evaluate's pdf and weight == f |cos| / pdf."""
    keys = rng.path_keys(seed, np.arange(n), np.zeros(n, np.uint64))
    wi, weight, pdf, _ = principled.sample(_record(mat, n, cos_o), rng.uniform(keys, 0), rng.uniform2(keys, 1))
    kept = pdf > 0
    stat, dof = chi2_directions(wi[kept], lambda w: principled.evaluate(_record(mat, len(w), cos_o), w)[1],
                                n_theta=24, n_phi=48, normalise=True, theta_peaks=(np.arccos(cos_o),))
    assert stat < chi2_quantile(dof), (stat, dof)
    m = 4000
    f, pdf_eval = principled.evaluate(_record(mat, m, cos_o), wi[:m])
    ok = pdf[:m] > 0
    assert np.allclose(pdf_eval[ok], pdf[:m][ok], rtol=1e-6)
    assert np.allclose(weight[:m][ok], f[ok] * np.abs(wi[:m, 2])[ok, None] / pdf[:m][ok, None], rtol=1e-6)


@pytest.mark.parametrize("cos_o", (1.0, 0.3))
def test_multiscatter_sampling_chi_square_and_weights(cos_o):
    """The compensated lobes keep their sampling density; weight == f |cos| / pdf and pdf == evaluate's pdf."""
    n = 400_000
    mat = Materials(albedo=[[0.5, 0.4, 0.3]], emission=[[0, 0, 0]], specular_tint=[[1, 1, 1]], specular_alpha=[0.3],
                    specular_eta=[1.5], specular_multiscatter=[1.0], metal_f0=[[0.6, 0.5, 0.4]],
                    metal_f90=[[1, 1, 1]], metal_alpha=[0.5], metal_multiscatter=[1.0])
    _check_sampling(mat, cos_o, n, seed=11)


def test_scale_is_one_for_smooth_lobes_and_single_scattering():
    mu = np.array([1.0, 0.5, 0.1])                 # (at exactly grazing even alpha 1e-4 loses a little)
    assert np.all(albedo.multiscatter_scale(mu, np.zeros(3), np.ones((3, 3))) == pytest.approx(1.0, abs=1e-3))
    rec = _record(_metal(0.0, multiscatter=True), 3, 0.5)
    assert np.array_equal(rec.metal_scale, np.ones((3, 3)))
    rec = _record(_metal(0.7, multiscatter=False), 3, 0.5)
    assert np.array_equal(rec.metal_scale, np.ones((3, 3)))


def _glass(roughness, multiscatter, eta=1.5):
    return Materials(albedo=[[0, 0, 0]], emission=[[0, 0, 0]], glass_tint=[[1, 1, 1]], glass_alpha=[roughness ** 2],
                     glass_eta=[eta], glass_multiscatter=[float(multiscatter)])


def _glass_energy(mat, cos_o, outside, n=200_000, seed=9):
    """R + T from one side: the mean sampled weight in the energy form (transmission x etap²)."""
    keys = rng.path_keys(seed, np.arange(n), np.zeros(n, np.uint64))
    wo = np.tile([np.sqrt(1 - cos_o * cos_o), 0.0, cos_o], (n, 1))
    rec = principled.prepare(mat, np.zeros(n, np.int64), np.tile([0.0, 0.0, 1.0], (n, 1)), wo,
                             np.full(n, outside), principled.active_lobes(mat))
    wi, weight, _, _ = principled.sample(rec, rng.uniform(keys, 0), rng.uniform2(keys, 1))
    eta = mat.glass_eta[0]
    etap = eta if outside else 1.0 / eta
    energy = weight[:, 1] * np.where(wi[:, 2] < 0.0, etap * etap, 1.0)
    return energy.mean(), energy.std() / np.sqrt(n)


@pytest.mark.parametrize("roughness", ROUGHNESS)
@pytest.mark.parametrize("outside", (True, False), ids=("outside", "inside"))
def test_rough_glass_reflects_and_transmits_everything(roughness, outside):
    """Multiscatter GGX glass: R + T = 1 from either side (inside with total internal reflection), as smooth glass;
    single scattering loses a few per cent at high roughness (the negative control)."""
    for cos_o in COS_O:
        mean, se = _glass_energy(_glass(roughness, True), cos_o, outside)
        assert abs(mean - 1.0) < 0.01 + 4 * se, (cos_o, mean, se)
    if roughness == 1.0:
        lost = _glass_energy(_glass(roughness, False), 0.5, outside)[0]
        assert lost < 0.97, lost


@pytest.mark.parametrize("coat_roughness", (0.0, 0.1, 0.5, 1.0))
def test_white_coat_over_the_layered_white_base_conserves_energy(coat_roughness):
    """Coat over specular over base, all white: what each layer takes from those below it reflects itself."""
    mat = Materials(albedo=[[1, 1, 1]], emission=[[0, 0, 0]], specular_tint=[[1, 1, 1]], specular_alpha=[0.25],
                    specular_eta=[1.5], specular_multiscatter=[1.0], coat=[[1, 1, 1]],
                    coat_alpha=[coat_roughness ** 2], coat_eta=[1.5], coat_multiscatter=[1.0])
    for cos_o in COS_O:
        mean, se = _albedo_sampled(mat, cos_o)
        assert abs(mean - 1.0) < 0.01 + 4 * se, (cos_o, mean, se)


def test_coat_sampling_chi_square_and_weights():
    """The coat lobe's sampling density and weights agree with evaluate (pdf, f |cos| / pdf)."""
    n, cos_o = 400_000, 0.6
    mat = Materials(albedo=[[0.5, 0.4, 0.3]], emission=[[0, 0, 0]], metal_f0=[[0.3, 0.3, 0.3]], metal_f90=[[1, 1, 1]],
                    metal_alpha=[0.4], coat=[[0.8, 0.8, 0.8]], coat_tint=[[0.4, 0.6, 0.8]], coat_alpha=[0.05],
                    coat_eta=[1.5], coat_multiscatter=[1.0])
    rec = _record(mat, 8, cos_o)
    assert principled.COAT in rec.active and rec.p[:, principled.COAT].min() > 0
    _check_sampling(mat, cos_o, n, seed=13)
