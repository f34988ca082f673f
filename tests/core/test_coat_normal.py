"""The coat on its own normal (the Principled BSDF's Coat Normal; bsdfs/principled.py BSDFRecord.nc): sampling
against the record's pdf (chi-square, TESTING.md B), weight = f |cos| / pdf, the coat's reflection peak about its
own normal, energy at most one, and a record whose coat normal equals the shading normal equal, bit for bit, to
one without."""
import numpy as np
import pytest

from chi2 import chi2_directions, chi2_quantile, sphere_integral
from engine_core import Materials
from engine_core.bsdfs import principled
from engine_core.sampling import rng

N = 1_000_000
WO = np.array([0.3, 0.1, 0.95]) / np.linalg.norm([0.3, 0.1, 0.95])
TILT = np.array([np.sin(0.35), 0.0, np.cos(0.35)])          # the coat normal, 20 degrees off the shading normal


def _material(coat_alpha=0.04):
    return Materials(albedo=[[0.5, 0.4, 0.3]], emission=[[0, 0, 0]], specular_tint=[[1, 1, 1]], specular_alpha=[0.2],
                     specular_eta=[1.5], coat=[[1, 1, 1]], coat_alpha=[coat_alpha], coat_eta=[1.5])


def _record(n, nc=TILT, mat=None):
    mat = mat or _material()
    ns = np.tile([0.0, 0.0, 1.0], (n, 1))
    coat_normal = None if nc is None else np.tile(nc, (n, 1))
    return principled.prepare(mat, np.zeros(n, np.int64), ns, np.tile(WO, (n, 1)), np.ones(n, bool),
                              principled.active_lobes(mat), nc=coat_normal)


def _samples(n, seed, nc=TILT, mat=None):
    keys = rng.path_keys(seed, np.arange(n), np.zeros(n, np.uint64))
    return principled.sample(_record(n, nc, mat), rng.uniform(keys, 0), rng.uniform2(keys, 1))


@pytest.mark.parametrize("coat_alpha", [0.04, 0.3])
def test_coat_normal_sampling_chi_square(coat_alpha):
    mat = _material(coat_alpha)
    wi, _, pdf, _ = _samples(N, 11, mat=mat)
    kept = pdf > 0
    stat, dof = chi2_directions(wi[kept], lambda w: principled.evaluate(_record(len(w), mat=mat), w)[1],
                                n_theta=32, n_phi=64, normalise=True, n_quad=4)
    assert stat < chi2_quantile(dof), (stat, dof)
    # negative control: the same samples against the pdf of the coat on the shading normal
    stat, dof = chi2_directions(wi[kept], lambda w: principled.evaluate(_record(len(w), nc=None, mat=mat), w)[1],
                                n_theta=32, n_phi=64, normalise=True, n_quad=4)
    assert stat > chi2_quantile(dof), (stat, dof)


def test_weight_is_f_cos_over_pdf_and_the_coat_peak_follows_its_normal():
    n = 4000
    wi, weight, pdf, delta = _samples(n, 12)
    f, pdf_eval = principled.evaluate(_record(n), wi)
    ok = (pdf > 0) & ~delta
    assert ok.mean() > 0.9
    assert np.allclose(pdf_eval[ok], pdf[ok], rtol=1e-6)
    assert np.allclose(weight[ok], f[ok] * (np.abs(wi[ok, 2]) / pdf[ok])[:, None], rtol=1e-6)
    # the coat's mirror direction about its own normal is where f peaks (the coat is the sharpest lobe)
    mirror = 2.0 * (WO @ TILT) * TILT - WO
    flat_mirror = np.array([-WO[0], -WO[1], WO[2]])
    f_m = principled.evaluate(_record(2), np.stack([mirror, flat_mirror]))[0].sum(axis=1)
    assert f_m[0] > 5.0 * f_m[1], f_m


def test_energy_at_most_one_with_a_tilted_coat():
    white = Materials(albedo=[[0.0, 0.0, 0.0]], emission=[[0, 0, 0]], coat=[[1, 1, 1]], coat_alpha=[0.09],
                      coat_eta=[1.5], metal_f0=[[1, 1, 1]], metal_f90=[[1, 1, 1]], metal_alpha=[0.2])
    total = sphere_integral(lambda w: principled.evaluate(_record(len(w), mat=white), w)[0].max(axis=1)
                            * np.abs(w[:, 2]), n_theta=96, n_phi=96)
    assert 0.5 < total <= 1.0 + 2e-3, total


def test_coat_normal_equal_to_the_shading_normal_changes_nothing():
    n = 1000
    keys = rng.path_keys(3, np.arange(n), np.zeros(n, np.uint64))
    u_lobe, u = rng.uniform(keys, 0), rng.uniform2(keys, 1)
    a = principled.sample(_record(n, nc=None), u_lobe, u)
    b = principled.sample(_record(n, nc=np.array([0.0, 0.0, 1.0])), u_lobe, u)
    for x, y in zip(a, b):
        assert np.array_equal(x, y)
