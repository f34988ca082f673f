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


def graded_edges(edges, peaks, lo, hi, smallest=1e-4, largest=0.4, n=24):
    """``edges`` plus panels around each peak whose widths grow geometrically from ``smallest`` to ``largest``."""
    extra = [np.asarray(edges, float)]
    offsets = np.concatenate([[0.0], np.geomspace(smallest, largest, n)])
    for p in peaks:
        extra += [p - offsets, p + offsets]
    return np.unique(np.clip(np.concatenate(extra), lo, hi))


def cell_integrals(pdf_fn, theta_edges, phi_edges, n_quad=8, theta_peaks=(), phi_peaks=()):
    """Integral of pdf_fn (per sr, called on (M, 3) directions) over every (theta, phi) cell; (T, P) array.

    Cells are split at extra edges graded toward theta_peaks / phi_peaks (sharp features: a narrow specular lobe
    is ~1e-3 rad wide in phi at grazing incidence), integrated panel by panel and summed back into the cells.
    """
    theta_edges, phi_edges = np.asarray(theta_edges, float), np.asarray(phi_edges, float)
    t_fine = graded_edges(theta_edges, theta_peaks, theta_edges[0], theta_edges[-1])
    p_fine = graded_edges(phi_edges, phi_peaks, phi_edges[0], phi_edges[-1])
    th, wth = _panel_nodes(t_fine, n_quad)
    ph, wph = _panel_nodes(p_fine, n_quad)
    TH, PH = np.meshgrid(th.ravel(), ph.ravel(), indexing="ij")
    vals = pdf_fn(directions(TH, PH).reshape(-1, 3)).reshape(TH.shape)
    vals = vals * (np.sin(TH) * np.outer(wth.ravel(), wph.ravel()))
    panels = vals.reshape(len(t_fine) - 1, n_quad, len(p_fine) - 1, n_quad).sum(axis=(1, 3))
    ti = np.searchsorted(t_fine, theta_edges[:-1])
    pi_ = np.searchsorted(p_fine, phi_edges[:-1])
    return np.add.reduceat(np.add.reduceat(panels, ti, axis=0), pi_, axis=1)


def sphere_integral(fn, theta_peaks=(), phi_peaks=(), n_theta=64, n_phi=64, n_quad=6):
    """Integral of fn over the sphere, with panels graded toward the given peaks; theta = pi/2 is always an edge,
    so a pdf that jumps at the horizon is integrated accurately."""
    t_edges = np.unique(np.append(np.linspace(0, np.pi, n_theta + 1), np.pi / 2))
    return cell_integrals(fn, t_edges, np.linspace(0, 2 * np.pi, n_phi + 1), n_quad, theta_peaks, phi_peaks).sum()


def chi2_directions(wi, pdf_fn, n_theta=21, n_phi=41, n_quad=8, theta_max=np.pi, normalise=False,
                    theta_peaks=(), phi_peaks=()):
    """Pearson chi-square of directions wi (N, 3) about +z against pdf_fn(w) (per sr); returns (stat, dof).

    The grid covers theta in [0, theta_max]; a sample outside it makes the test fail (stat = inf). Cells expecting
    fewer than 5 samples are pooled into one; theta_peaks / phi_peaks refine the
    quadrature (cell_integrals). normalise=True scales the expected counts to sum to N: use it when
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
                           n_quad, theta_peaks, phi_peaks).ravel()
    return chi2_cells(observed, n * cells / (cells.sum() if normalise else 1.0))


def chi2_cells(observed, expected):
    """Pearson chi-square with cells below 5 expected counts pooled into one; (statistic, dof)."""
    observed, expected = np.ravel(observed).astype(float), np.ravel(expected)
    small = expected < 5
    obs = np.append(observed[~small], observed[small].sum())
    exp = np.append(expected[~small], expected[small].sum())
    keep = exp > 0
    if np.any(obs[~keep] > 0):
        return np.inf, 1
    return np.sum((obs[keep] - exp[keep]) ** 2 / exp[keep]), keep.sum() - 1


def chi2_quantile(dof, alpha=ALPHA):
    """Upper quantile of chi-square(dof) by the Wilson-Hilferty approximation."""
    z = NormalDist().inv_cdf(1 - alpha)
    return dof * (1 - 2 / (9 * dof) + z * np.sqrt(2 / (9 * dof))) ** 3


def z_quantile(alpha=ALPHA):
    """Two-sided standard-normal critical value at level alpha."""
    return NormalDist().inv_cdf(1 - alpha / 2)
