"""Sampling with per-hit (textured) parameters (TESTING.md B): a shader program's roughness, metallic colour or
IOR reaches principled.prepare as one value per row (``values``), and each row must be sampled, and its pdf
evaluated, with its own value. Rows of two roughnesses (and two glass IORs) are interleaved in one record; the
samples of each group pass a chi-square test against the pdf of that group's constant material, and fail it
against the other group's (the negative control: a mix-up of rows would pass one and fail the other)."""
import numpy as np
import pytest

from chi2 import chi2_directions, chi2_quantile
from engine_core.bsdfs import principled
from engine_core.sampling import rng

from analytic_scenes import mixed_material

N = 1_000_000
WO = (0.6, 0.0, 0.8)


def _material(**kw):
    return mixed_material(**kw)


def _record(mat, n, values=None):
    ns = np.tile([0.0, 0.0, 1.0], (n, 1))
    wo = np.tile(np.asarray(WO) / np.linalg.norm(WO), (n, 1))
    return principled.prepare(mat, np.zeros(n, np.int64), ns, wo, np.ones(n, bool), principled.active_lobes(mat),
                              values=values)


CASES = {"roughness": ("metal_alpha", 0.08, 0.5), "specular roughness": ("specular_alpha", 0.05, 0.6),
         "glass roughness": ("glass_alpha", 0.1, 0.45), "glass ior": ("glass_eta", 1.2, 2.2)}


def _grouped_samples(field, a, b, seed):
    group = np.arange(N) % 2 == 1                                   # interleaved: rows 0, 2, ... a; 1, 3, ... b
    values = {field: np.where(group, b, a)}
    keys = rng.path_keys(seed, np.arange(N), np.zeros(N, np.uint64))
    wi, _, pdf, _ = principled.sample(_record(_material(), N, values), rng.uniform(keys, 0), rng.uniform2(keys, 1))
    return wi, pdf, group


def _stat(wi, field, value):
    mat = _material(**{field: [value]})
    return chi2_directions(wi, lambda w: principled.evaluate(_record(mat, len(w)), w)[1], n_theta=24, n_phi=48,
                           normalise=True)


@pytest.mark.parametrize("case", list(CASES))
def test_per_row_parameters_sample_their_own_lobe(case):
    field, a, b = CASES[case]
    wi, pdf, group = _grouped_samples(field, a, b, seed=31)
    for rows, own, other in ((~group, a, b), (group, b, a)):
        kept = rows & (pdf > 0)
        stat, dof = _stat(wi[kept], field, own)
        assert stat < chi2_quantile(dof), (case, own, stat, dof)
        stat, dof = _stat(wi[kept], field, other)                  # negative control
        assert stat > chi2_quantile(dof), (case, other, stat, dof)


def test_per_row_pdf_and_weight_match_the_constant_material():
    """evaluate() on the interleaved record equals evaluate() on each constant material, row for row."""
    field, a, b = CASES["roughness"]
    n = 4000
    group = np.arange(n) % 2 == 1
    wi = np.random.default_rng(5).normal(size=(n, 3))
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    wi[:, 2] = np.abs(wi[:, 2])
    f, pdf = principled.evaluate(_record(_material(), n, {field: np.where(group, b, a)}), wi)
    for rows, value in ((~group, a), (group, b)):
        f_c, pdf_c = principled.evaluate(_record(_material(**{field: [value]}), int(rows.sum())), wi[rows])
        assert np.allclose(f[rows], f_c, rtol=1e-12, atol=0) and np.allclose(pdf[rows], pdf_c, rtol=1e-12, atol=0)
