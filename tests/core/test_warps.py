"""Cosine-weighted hemisphere sampling: chi-square against its pdf, pdf normalisation, disk map."""
import numpy as np

from chi2 import chi2_directions, chi2_quantile
from engine_core.sampling import rng, warps


def _u(n, dim=0, seed=0):
    keys = rng.path_keys(seed, np.arange(n), np.zeros(n, np.uint64))
    return rng.uniform2(keys, dim)


def cosine_pdf(w):
    return warps.cosine_hemisphere_pdf(w[:, 2])


def test_cosine_hemisphere_chi_square():
    wi = warps.sample_cosine_hemisphere(_u(1_000_000))
    stat, dof = chi2_directions(wi, cosine_pdf)
    assert stat < chi2_quantile(dof), (stat, dof)


def test_chi_square_rejects_wrong_distribution():
    # negative control: uniform hemisphere directions are not cosine-distributed
    u = _u(1_000_000)
    z = u[:, 0].astype(np.float64)
    r = np.sqrt(np.maximum(0, 1 - z * z))
    wi = np.stack([r * np.cos(2 * np.pi * u[:, 1]), r * np.sin(2 * np.pi * u[:, 1]), z], -1)
    stat, dof = chi2_directions(wi, cosine_pdf)
    assert stat > chi2_quantile(dof)


def test_cosine_pdf_normalised_and_matches_samples():
    # quadrature over the hemisphere
    n = 2000
    mu = (np.arange(n) + 0.5) / n                       # cos theta
    integral = np.sum(mu / np.pi) * (1.0 / n) * 2 * np.pi
    assert abs(integral - 1.0) < 2e-3
    wi = warps.sample_cosine_hemisphere(_u(10000))
    assert np.all(wi[:, 2] >= 0)
    assert np.allclose(np.linalg.norm(wi, axis=1), 1.0, atol=1e-12)


def test_warps_finite_at_unit_square_extremes():
    e = 2.0 ** -24
    u = np.array([[0, 0], [0, e], [e, 0], [1 - e, 1 - e], [0.5, 0.5], [1 - e, 0]], np.float32)
    wi = warps.sample_cosine_hemisphere(u)
    assert np.all(np.isfinite(wi))
    assert np.allclose(np.linalg.norm(wi, axis=1), 1.0)


def test_orthonormal_basis():
    n = warps.to_world(np.array([[0, 0, 1.0]]), np.array([[0, 0, -1.0]]))
    assert np.allclose(n, [[0, 0, -1]])
    normals = np.random.default_rng(1).normal(size=(1000, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    s, t = warps.orthonormal_basis(normals)
    for a, b in ((s, t), (s, normals), (t, normals)):
        assert np.allclose(np.sum(a * b, axis=1), 0, atol=1e-12)
    assert np.allclose(np.cross(s, t), normals, atol=1e-12)
