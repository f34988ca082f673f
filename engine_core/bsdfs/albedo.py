"""Directional albedo of single-scattering GGX reflection, and the energy compensation built on it (Multiscatter GGX).

One bounce off GGX microfacets keeps the fraction E(mu, r) = ∫ f_ss cos θi dωi of the light arriving from
mu = cos θo (F = 1): at roughness 1 and normal incidence only 0.31; the rest would leave after more bounces between
the microfacets, which single scattering drops. Multiscatter GGX (Blender's default distribution) puts it back as a
scale on the single-scattering lobe (Turquin 2019, with the multi-bounce Fresnel of Kulla & Conty 2017):

    f_ms(wo, wi) = f_ss(wo, wi) · s(mu_o),   s = 1 + F_ms (1 - E(mu_o)) / E(mu_o),
    F_ms = F_avg E_avg / (1 - F_avg (1 - E_avg))                                              (dimensionless)

with E_avg = 2 ∫ E mu dmu and F_avg the cosine-weighted mean Fresnel of the lobe. For F = 1 the scaled lobe reflects
exactly E · s = 1 from every direction (a white rough metal in a white furnace is 1). A layer's albedo (what it takes
from the base below it) is ∫ f cos = E_F(mu_o) · s, with E_F the same integral with the dielectric's Fresnel.

The tables (ggx_albedo.npz) come from tools/make_ggx_tables.py; lookups interpolate linearly on uniform grids in mu,
roughness r = sqrt(alpha) and sqrt(F0). Every function is vectorised over rows (N,).
"""
import pathlib

import numpy as np

_PATH = pathlib.Path(__file__).with_name("ggx_albedo.npz")
_TABLES = None


def _tables():
    global _TABLES
    if _TABLES is None:
        with np.load(_PATH) as t:
            _TABLES = {k: t[k].astype(np.float64) for k in t.files}
    return _TABLES


def _coord(x, n):
    """Cell index (N,) and fraction (N,) of x in [0, 1] on a uniform grid of n points (clamped at the ends)."""
    t = np.clip(np.asarray(x, np.float64), 0.0, 1.0) * (n - 1)
    i = np.minimum(t.astype(np.int64), n - 2)
    return i, t - i


def _lerp2(table, x, y, k=None):
    """table (X, Y) at (x, y) in [0, 1]², bilinear; with k (N,), the layers table[:, :, k] of an (X, Y, K) table."""
    i, fx = _coord(x, table.shape[0])
    j, fy = _coord(y, table.shape[1])
    at = (lambda a, b: table[a, b]) if k is None else (lambda a, b: table[a, b, k])
    return (at(i, j) * (1 - fy) + at(i, j + 1) * fy) * (1 - fx) + (at(i + 1, j) * (1 - fy) + at(i + 1, j + 1) * fy) * fx


def ggx_albedo(mu, rough):
    """E(mu, r) (N,): single-scattering GGX albedo with F = 1, in (0, 1]; mu = cos θo, r = sqrt(alpha)."""
    return _lerp2(_tables()["E"], mu, rough)


def ggx_albedo_avg(rough):
    """E_avg(r) (N,) = 2 ∫ E(mu, r) mu dmu."""
    table = _tables()["E_avg"]
    i, f = _coord(rough, len(table))
    return table[i] * (1 - f) + table[i + 1] * f


def _f0_coord(f0):
    """sqrt(F0) is the table's uniform axis (F0 = 0 .. 0.98): dielectrics cluster near F0 = 0.04."""
    return np.sqrt(np.clip(np.asarray(f0, np.float64), 0.0, 1.0))


def dielectric_albedo(mu, rough, f0):
    """E_F(mu, r, F0) (N,): single-scattering GGX reflection albedo with the dielectric Fresnel of normal-incidence
    reflectance F0 (eta = (1 + sqrt F0) / (1 - sqrt F0)); trilinear in (mu, r, sqrt F0)."""
    return _lerp3(_tables()["E_F"], mu, rough, _f0_coord(f0) / np.sqrt(0.98))


def _lerp3(table, x, y, z):
    """table (X, Y, Z) at (x, y, z) in [0, 1]³, trilinear."""
    k, fz = _coord(z, table.shape[2])
    return _lerp2(table, x, y, k) * (1 - fz) + _lerp2(table, x, y, k + 1) * fz


GLASS_SQRT_F0_MAX = 0.5     # the glass table's last column: F0 = 0.25, eta = 3 (denser media are clamped to it)


def glass_albedo(mu, rough, etap):
    """E_glass (N,): R + T of single-scattering rough glass in the energy form, seen from a side with relative
    index etap = n_far / n_near (> 1 entering the denser medium, < 1 leaving it, with total internal reflection).
    mu = |cos θo|, rough = sqrt(alpha). The Multiscatter GGX glass lobe is the single-scattering one / E_glass."""
    etap = np.asarray(etap, np.float64)
    inside = etap < 1.0
    e = np.where(inside, 1.0 / etap, etap)
    z = ((e - 1.0) / (e + 1.0)) / GLASS_SQRT_F0_MAX
    table = _tables()["E_glass"]
    out = np.empty(len(etap))
    for side in (0, 1):
        rows = np.flatnonzero(inside == bool(side))
        if len(rows):
            out[rows] = _lerp3(table[..., side], np.take(mu, rows), np.take(rough, rows), z[rows])
    return out


def fresnel_avg(f0):
    """F_avg(F0) (N,) = 2 ∫ F(mu) mu dmu of the dielectric with normal-incidence reflectance F0."""
    table = _tables()["F_avg"]
    i, f = _coord(_f0_coord(f0) / np.sqrt(0.98), len(table))
    return table[i] * (1 - f) + table[i + 1] * f


def multiscatter_scale(mu, rough, F_avg):
    """s (N, 3) = 1 + F_ms (1 - E) / E: the factor that turns single- into multiple-scattering GGX.

    mu (N,) = cos θo; rough (N,) = sqrt(alpha); F_avg (N, 3) the lobe's mean Fresnel (Schlick: F0 + (F90 - F0)/21;
    a dielectric: fresnel_avg). 1 at r = 0; at most 1/E(mu, r) (~3.3 at r = 1, mu = 1). Finite at mu = 0."""
    E = np.maximum(ggx_albedo(mu, rough), 1e-3)[:, None]
    E_avg = ggx_albedo_avg(rough)[:, None]
    F_avg = np.clip(np.asarray(F_avg, np.float64), 0.0, 1.0)
    F_ms = F_avg * E_avg / np.maximum(1.0 - F_avg * (1.0 - E_avg), 1e-6)
    return 1.0 + F_ms * (1.0 - E) / E
