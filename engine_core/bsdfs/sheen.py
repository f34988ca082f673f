"""Microfiber sheen (Cycles' Sheen BSDF and the Principled BSDF's sheen layer): an LTC lobe with a tabulated albedo.

After Zeltner, Burley, Chiang 2022, "Practical Multiple-Scattering Sheen Using Linearly Transformed Cosines", as
Cycles renders it: per view cosine mu = cos θo and roughness r the lobe is

    f(wo, wi) cos θi = w A(mu, r) D(wi; a, b)                                                        [sr⁻¹]
    D(w) = z a² / (π ((a x + b z)² + (a y)² + z²)²),   w = (x, y, z) unit, z > 0                    [sr⁻¹]

in the frame whose x axis is wo's projection on the tangent plane (wo = (sin θo, 0, cos θo)). D is the clamped
cosine lobe z / π carried by the linear map M = [[1, 0, -b], [0, 1, 0], [0, 0, a]] (an LTC, Heitz et al. 2016:
D(w) = D_o(M⁻¹w / |M⁻¹w|) |det M⁻¹| / |M⁻¹w|³ with M⁻¹ ∝ [[a, 0, b], [0, a, 0], [0, 0, 1]]), so for a > 0 it
integrates to exactly 1 over the upper hemisphere; w (the lobe's weight x tint) times the albedo A is what the lobe
reflects: ∫ f cos θi dωi = w A(mu, r). Sampling draws a cosine direction and applies M: pdf = D, and the sample
weight f cos / pdf = w A exactly.

The table (sheen_ltc.npz: a, b, A on a uniform 32 x 32 grid over mu in [0, 1] and r in [0, 1], bilinear, r clamped
to [1e-3, 1] as Cycles does) is MEASURED from the Cycles of the bpy wheel by tools/make_sheen_table.py (Sheen BSDF,
Microfiber, under delta sun lights with direct light only, fitted by least squares: relative RMS residual ~5e-7 at
roughness >= 0.15, up to 2e-2 at roughness 1e-3); not copied from Cycles' source and not derived from the paper's
volume model. The grazing mu node (no pixels measure it) is extrapolated from the next two. Rows where the lobe is
degenerate (a < 1e-5 or A < 1e-5) carry nothing, as in Cycles.

Sides: one-sided in the given frame: f, pdf and the weight are 0 unless wo_z > 0 and wi_z > 0.
"""
import pathlib

import numpy as np

from ..sampling.warps import sample_concentric_disk
from .albedo import _lerp2

_PATH = pathlib.Path(__file__).with_name("sheen_ltc.npz")
_TABLES = None
R_MIN = 1e-3


def _tables():
    global _TABLES
    if _TABLES is None:
        with np.load(_PATH) as t:
            _TABLES = {k: t[k].astype(np.float64) for k in ("a", "b", "albedo")}
    return _TABLES


def lookup(mu, roughness):
    """(a, b, A) (N,) each: the LTC parameters and the albedo at mu = cos θo, Blender's sheen roughness r.
    Degenerate rows (a < 1e-5 or A < 1e-5) get A = 0 (and a = 1, b = 0, a harmless cosine lobe)."""
    t = _tables()
    mu = np.clip(np.asarray(mu, np.float64), 0.0, 1.0)
    r = np.clip(np.nan_to_num(np.asarray(roughness, np.float64), nan=0.5), R_MIN, 1.0)
    a, b, A = (_lerp2(t[k], mu, r) for k in ("a", "b", "albedo"))
    bad = (np.abs(a) < 1e-5) | (A < 1e-5)
    return np.where(bad, 1.0, a), np.where(bad, 0.0, b), np.where(bad, 0.0, np.maximum(A, 0.0))


def albedo(mu, roughness):
    """A(mu, r) (N,): the fraction of light a white sheen of weight 1 reflects seen from cos θo = mu."""
    return lookup(mu, roughness)[2]


def _frame(wo):
    """(cos φo, sin φo) (N,) of wo's azimuth in the caller's frame; (1, 0) where wo is the normal."""
    rho = np.hypot(wo[:, 0], wo[:, 1])
    ok = rho > 1e-12
    safe = np.where(ok, rho, 1.0)
    return np.where(ok, wo[:, 0] / safe, 1.0), np.where(ok, wo[:, 1] / safe, 0.0)


def _to_lobe(wo, w):
    c, s = _frame(wo)
    return np.stack([c * w[:, 0] + s * w[:, 1], -s * w[:, 0] + c * w[:, 1], w[:, 2]], axis=1)


def density(a, b, w):
    """D(w) (N,) in sr⁻¹ for w (N, 3) unit in the lobe frame; 0 for z <= 0."""
    x, y, z = w[:, 0], w[:, 1], w[:, 2]
    L2 = (a * x + b * z) ** 2 + (a * y) ** 2 + z * z
    return np.where(z > 0.0, z * a * a / (np.pi * np.maximum(L2, 1e-300) ** 2), 0.0)


def pdf(a, b, wo, wi):
    """Solid-angle pdf (N,) of ``sample``: D(wi) in the lobe frame of wo; 0 unless wo_z > 0 and wi_z > 0."""
    ok = (wo[:, 2] > 0.0) & (wi[:, 2] > 0.0)
    return np.where(ok, density(a, b, _to_lobe(wo, wi)), 0.0)


def eval_f(weight, a, b, wo, wi):
    """f(wo, wi) (N, 3) in sr⁻¹ (without the cosine): weight D(wi) / cos θi, with weight (N, 3) = w x A(mu).
    D / cos θi = a² / (π L⁴) is evaluated without the division, so f stays finite at cos θi -> 0."""
    ok = (wo[:, 2] > 0.0) & (wi[:, 2] > 0.0)
    w = _to_lobe(wo, wi)
    L2 = (a * w[:, 0] + b * w[:, 2]) ** 2 + (a * w[:, 1]) ** 2 + w[:, 2] ** 2
    return weight * np.where(ok, a * a / (np.pi * np.maximum(L2, 1e-300) ** 2), 0.0)[:, None]


def sample(weight, a, b, wo, u):
    """Importance-sample wi ~ D: (wi (N, 3) unit, local frame; weight (N, 3) = f |cos θi| / pdf = the lobe's
    weight exactly; pdf (N,)). Rows with wo_z <= 0 get weight 0 and pdf 0. u (N, 2) in [0, 1)."""
    d = sample_concentric_disk(u)
    z0 = np.sqrt(np.maximum(1.0 - d[:, 0] ** 2 - d[:, 1] ** 2, 0.0))
    v = np.stack([d[:, 0] - b * z0, d[:, 1], a * z0], axis=1)           # M applied to a cosine direction
    v /= np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-300)
    c, s = _frame(wo)
    wi = np.stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1], v[:, 2]], axis=1)
    p = density(a, b, v)
    ok = (wo[:, 2] > 0.0) & (p > 0.0)
    return wi, np.where(ok[:, None], weight, 0.0), np.where(ok, p, 0.0)
