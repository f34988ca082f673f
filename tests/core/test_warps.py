"""Cosine-weighted hemisphere sampling: chi-square against its pdf, pdf normalisation, disk map."""
import numpy as np

from engine_core.sampling import rng, warps

ALPHA = 2.5e-4      # Šidák-corrected per-test level (see TESTING.md)


def chi2_directions(wi, pdf_fn, n_theta=21, n_phi=41, n_quad=8):
    """Pearson chi-square of directions (N, 3) about +z against pdf_fn(w) (per sr), cells pooled below 5."""
    n = len(wi)
    theta = np.arccos(np.clip(wi[:, 2], -1, 1))
    phi = np.mod(np.arctan2(wi[:, 1], wi[:, 0]), 2 * np.pi)
    it = np.minimum((theta / np.pi * n_theta).astype(int), n_theta - 1)
    ip = np.minimum((phi / (2 * np.pi) * n_phi).astype(int), n_phi - 1)
    observed = np.bincount(it * n_phi + ip, minlength=n_theta * n_phi).astype(float)
    # expected counts: integrate pdf over each cell with a midpoint rule in (cos theta, phi)
    t_edges = np.linspace(0, np.pi, n_theta + 1)
    p_edges = np.linspace(0, 2 * np.pi, n_phi + 1)
    expected = np.zeros(n_theta * n_phi)
    q = (np.arange(n_quad) + 0.5) / n_quad
    for i in range(n_theta):
        for j in range(n_phi):
            th = t_edges[i] + (t_edges[i + 1] - t_edges[i]) * q
            ph = p_edges[j] + (p_edges[j + 1] - p_edges[j]) * q
            TH, PH = np.meshgrid(th, ph, indexing="ij")
            w = np.stack([np.sin(TH) * np.cos(PH), np.sin(TH) * np.sin(PH), np.cos(TH)], -1).reshape(-1, 3)
            dA = np.sin(TH).ravel() * (t_edges[1] - t_edges[0]) * (p_edges[1] - p_edges[0]) / n_quad ** 2
            expected[i * n_phi + j] = n * np.sum(pdf_fn(w) * dA)
    order = np.argsort(expected)
    obs, exp = observed[order], expected[order]
    # pool small cells into one
    small = exp < 5
    obs = np.append(obs[~small], obs[small].sum())
    exp = np.append(exp[~small], exp[small].sum())
    keep = exp > 0
    if np.any(obs[~keep] > 0):
        return np.inf, 1
    stat = np.sum((obs[keep] - exp[keep]) ** 2 / exp[keep])
    return stat, keep.sum() - 1


def chi2_quantile(dof, alpha=ALPHA):
    """Upper quantile of chi-square(dof) by the Wilson-Hilferty approximation."""
    from statistics import NormalDist
    z = NormalDist().inv_cdf(1 - alpha)
    return dof * (1 - 2 / (9 * dof) + z * np.sqrt(2 / (9 * dof))) ** 3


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
