"""Shared statistics for sampler tests: Pearson chi-square of sampled directions against a pdf, and quadrature.

Cells are a (theta, phi) grid about +z; each cell's expected count is the pdf integrated over the cell by a
tensor Gauss-Legendre rule (exact for smooth pdfs well below the cell size), evaluated in one vectorised call.
"""
from statistics import NormalDist

import numpy as np

ALPHA = 2.5e-4      # Šidák-corrected per-test level (see TESTING.md)


def _gauss(n):
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def _panel_nodes(edges, n_quad):
    """Composite Gauss-Legendre nodes and weights on the panels between sorted ``edges``: (P, q) each."""
    xq, wq = _gauss(n_quad)
    lo, width = edges[:-1, None], np.diff(edges)[:, None]
    return lo + width * xq[None, :], width * wq[None, :]


def directions(theta, phi):
    """Unit vectors (..., 3) from polar angle theta and azimuth phi about +z."""
    st = np.sin(theta)
    return np.stack([st * np.cos(phi), st * np.sin(phi), np.cos(theta) * np.ones_like(phi)], axis=-1)


def cell_integrals(pdf_fn, theta_edges, phi_edges, n_quad=8):
    """Integral of pdf_fn (per sr, called on (M, 3) directions) over every (theta, phi) cell; (T, P) array."""
    th, wth = _panel_nodes(np.asarray(theta_edges, float), n_quad)
    ph, wph = _panel_nodes(np.asarray(phi_edges, float), n_quad)
    TH, PH = np.meshgrid(th.ravel(), ph.ravel(), indexing="ij")
    vals = pdf_fn(directions(TH, PH).reshape(-1, 3)).reshape(TH.shape)
    vals = vals * (np.sin(TH) * np.outer(wth.ravel(), wph.ravel()))
    T, P = len(theta_edges) - 1, len(phi_edges) - 1
    return vals.reshape(T, n_quad, P, n_quad).sum(axis=(1, 3))


def sphere_integral(fn, theta_peaks=(), phi_peaks=(), n_theta=96, n_phi=96, fine=0.3, n_fine=60, n_quad=6):
    """Integral of fn over the sphere, with extra panels within +-fine rad of each peak's theta and phi.

    theta_peaks / phi_peaks: where fn is sharp (a specular direction, a critical angle); the horizon theta = pi/2
    is always a panel edge, so a pdf that jumps there is integrated accurately.
    """
    t_edges = [np.linspace(0, np.pi, n_theta + 1), [np.pi / 2]]
    t_edges += [np.clip(np.linspace(t - fine, t + fine, n_fine + 1), 0, np.pi) for t in theta_peaks]
    p_edges = [np.linspace(0, 2 * np.pi, n_phi + 1)]
    p_edges += [np.clip(np.linspace(p - fine, p + fine, n_fine + 1), 0, 2 * np.pi) for p in phi_peaks]
    return cell_integrals(fn, np.unique(np.concatenate(t_edges)), np.unique(np.concatenate(p_edges)), n_quad).sum()


def chi2_directions(wi, pdf_fn, n_theta=21, n_phi=41, n_quad=8, theta_max=np.pi, normalise=False):
    """Pearson chi-square of directions wi (N, 3) about +z against pdf_fn(w) (per sr); returns (stat, dof).

    The grid covers theta in [0, theta_max]; a sample outside it makes the test fail (stat = inf). Cells expecting
    fewer than 5 samples are pooled into one. normalise=True scales the expected counts to sum to N: use it when
    the sampler loses a fraction of its samples (weight 0) and only the surviving directions are passed in.
    """
    n = len(wi)
    theta = np.arccos(np.clip(wi[:, 2], -1, 1))
    if np.any(theta > theta_max * (1 + 1e-12)):
        return np.inf, 1
    phi = np.mod(np.arctan2(wi[:, 1], wi[:, 0]), 2 * np.pi)
    it = np.minimum((theta / theta_max * n_theta).astype(int), n_theta - 1)
    ip = np.minimum((phi / (2 * np.pi) * n_phi).astype(int), n_phi - 1)
    observed = np.bincount(it * n_phi + ip, minlength=n_theta * n_phi).astype(float)
    cells = cell_integrals(pdf_fn, np.linspace(0, theta_max, n_theta + 1), np.linspace(0, 2 * np.pi, n_phi + 1),
                           n_quad).ravel()
    expected = n * cells / (cells.sum() if normalise else 1.0)
    small = expected < 5
    obs = np.append(observed[~small], observed[small].sum())
    exp = np.append(expected[~small], expected[small].sum())
    keep = exp > 0
    if np.any(obs[~keep] > 0):
        return np.inf, 1
    stat = np.sum((obs[keep] - exp[keep]) ** 2 / exp[keep])
    return stat, keep.sum() - 1


def chi2_quantile(dof, alpha=ALPHA):
    """Upper quantile of chi-square(dof) by the Wilson-Hilferty approximation."""
    z = NormalDist().inv_cdf(1 - alpha)
    return dof * (1 - 2 / (9 * dof) + z * np.sqrt(2 / (9 * dof))) ** 3


def z_quantile(alpha=ALPHA):
    """Two-sided standard-normal critical value at level alpha."""
    return NormalDist().inv_cdf(1 - alpha / 2)
