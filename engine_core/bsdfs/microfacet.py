"""Isotropic GGX (Trowbridge-Reitz) microfacet distribution: D, Smith masking, visible-normal sampling.

The conductor and dielectric lobes are built from these pieces. Every direction is in the local shading frame
(z = macro normal), unit length, pointing away from the surface. ``alpha`` (N,) is the GGX width, alpha = roughness²
as in Blender. Below ``ALPHA_DELTA`` a lobe is a delta (perfect mirror or smooth glass): the lobe modules switch to
their delta path there, and the functions below clamp alpha to ALPHA_DELTA so they stay finite (D <= 1/(pi 1e-8)).

Masking is written in forms that stay finite at grazing: with r(w) = sqrt(w_z² + alpha² (w_x² + w_y²)),
    Lambda(w) = (r / |w_z| - 1) / 2,   G1(w) = 1 / (1 + Lambda) = 2 |w_z| / (|w_z| + r),
    G2(wo, wi) = 1 / (1 + Lambda(wo) + Lambda(wi)) = 2 |wo_z| |wi_z| / (r_o |wi_z| + r_i |wo_z|)   (height-correlated)
and the ratios G1 / |cos| and G2 / (|cos_o| |cos_i|) that the BSDFs need never divide by a cosine.
"""
import numpy as np

from ..vec import dot

ALPHA_DELTA = 1e-4     # below this alpha a lobe is treated as a delta distribution
_TINY = 1e-300         # keeps 0/0 out of guarded divisions; never reached by a physical configuration


def is_smooth(alpha):
    """True where the lobe is a delta (alpha < ALPHA_DELTA); (N,) bool."""
    return np.asarray(alpha, np.float64) < ALPHA_DELTA


def _alpha(alpha):
    return np.maximum(np.asarray(alpha, np.float64), ALPHA_DELTA)


def _r(a, w):
    """r(w) = sqrt(w_z² + alpha² sin² theta); >= alpha |sin| > 0 unless w = +-z."""
    s2 = w[:, 0] * w[:, 0] + w[:, 1] * w[:, 1]
    return np.sqrt(w[:, 2] * w[:, 2] + a * a * s2)


def ggx_d(alpha, wm):
    """GGX normal distribution D(wm) = alpha² / (pi (sin²θm + alpha² cos²θm)²), per steradian; (N,).

    Normalised as the projected area: integral of D(wm) cos θm over the hemisphere = 1. 0 for wm_z <= 0.
    Writing the denominator with sin² = x² + y² (not 1 - z²) keeps full precision near the peak.
    """
    a = _alpha(alpha)
    a2 = a * a
    z2 = wm[:, 2] * wm[:, 2]
    s2 = wm[:, 0] * wm[:, 0] + wm[:, 1] * wm[:, 1]
    den = np.maximum(s2 + a2 * z2, np.minimum(a2, 1.0))     # the bound holds for unit wm; guards wm = 0
    return np.where(wm[:, 2] > 0.0, a2 / (np.pi * den * den), 0.0)


def smith_lambda(alpha, w):
    """Smith Lambda(w) = (sqrt(1 + alpha² tan²θ) - 1) / 2 for GGX; (N,), capped at ~1e300 for w_z -> 0."""
    a = _alpha(alpha)
    return 0.5 * (_r(a, w) / np.maximum(np.abs(w[:, 2]), _TINY) - 1.0)


def smith_g1(alpha, w):
    """Smith masking G1(w) = 2 |w_z| / (|w_z| + r(w)) in [0, 1]; (N,); 0 at w_z = 0, 1 at normal incidence."""
    return np.abs(w[:, 2]) * smith_g1_div_cos(alpha, w)


def smith_g1_div_cos(alpha, w):
    """G1(w) / |w_z| = 2 / (|w_z| + r(w)), finite at w_z = 0 (-> 2 / alpha); (N,)."""
    a = _alpha(alpha)
    return 2.0 / np.maximum(np.abs(w[:, 2]) + _r(a, w), _TINY)


def smith_g2(alpha, wo, wi):
    """Height-correlated masking-shadowing G2 = 1 / (1 + Lambda(wo) + Lambda(wi)) in [0, 1]; (N,)."""
    return np.abs(wo[:, 2]) * np.abs(wi[:, 2]) * smith_g2_div_cos(alpha, wo, wi)


def smith_g2_div_cos(alpha, wo, wi):
    """G2 / (|wo_z| |wi_z|) = 2 / (r_o |wi_z| + r_i |wo_z|); finite unless both directions are exactly grazing."""
    a = _alpha(alpha)
    den = _r(a, wo) * np.abs(wi[:, 2]) + _r(a, wi) * np.abs(wo[:, 2])
    return 2.0 / np.maximum(den, 1e-150)      # caps f at double grazing (measure zero) far below overflow


def g2_over_g1(alpha, wo, wi):
    """G2(wo, wi) / G1(wo) = |wi_z| (|wo_z| + r_o) / (r_o |wi_z| + r_i |wo_z|) in [0, 1]: the sampling weight.

    At wo_z -> 0 it tends to 1 (the visible normals of a grazing view see no extra shadowing); 0 at wi_z = 0.
    """
    a = _alpha(alpha)
    r_o, r_i = _r(a, wo), _r(a, wi)
    zo, zi = np.abs(wo[:, 2]), np.abs(wi[:, 2])
    return zi * (zo + r_o) / np.maximum(r_o * zi + r_i * zo, _TINY)


def vndf_pdf(alpha, wo, wm):
    """Pdf of ``sample_vndf``, per steradian of wm: D_wo(wm) = G1(wo) max(0, wo.wm) D(wm) / wo_z; (N,).

    wo must have wo_z >= 0 (callers mirror an inside wo to the upper side first). Written as
    2 max(0, wo.wm) D(wm) / (wo_z + r(wo)), finite at wo_z = 0. Integrates to 1 over the hemisphere of wm.
    """
    return np.maximum(dot(wo, wm), 0.0) * ggx_d(alpha, wm) * smith_g1_div_cos(alpha, wo)


def sample_vndf(alpha, wo, u):
    """Sample a microfacet normal wm (N, 3) visible from wo with density D_wo(wm) (``vndf_pdf``).

    Spherical-cap method (Dupuy & Benyoub 2023): stretch wo by (alpha, alpha, 1) to the configuration where the
    microsurface is a hemisphere of unit normals, sample the visible normals of that hemisphere as a uniform point
    on the spherical cap {c : c_z >= -wo_z} added to wo, and unstretch the normal by (alpha, alpha, 1).
    wo (N, 3) with wo_z >= 0; u (N, 2) in [0, 1). Returns unit wm with wm_z > 0 and wo.wm >= 0 (up to rounding).
    """
    a = _alpha(alpha)
    u = np.asarray(u, np.float64)
    sx, sy, sz = a * wo[:, 0], a * wo[:, 1], wo[:, 2]
    inv = 1.0 / np.sqrt(sx * sx + sy * sy + sz * sz)
    sx, sy, sz = sx * inv, sy * inv, sz * inv
    phi = 2.0 * np.pi * u[:, 0]
    z = (1.0 - u[:, 1]) * (1.0 + sz) - sz                       # uniform in [-wo_z, 1]: the visible cap
    sin_t = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    wm = np.empty((len(z), 3))
    wm[:, 0] = a * (sin_t * np.cos(phi) + sx)
    wm[:, 1] = a * (sin_t * np.sin(phi) + sy)
    wm[:, 2] = z + sz                                           # >= 0 by construction
    length = np.sqrt(dot(wm, wm))
    degenerate = length <= _TINY            # h = 0 needs u_1 = 1 exactly, which the sampler never emits
    wm /= np.where(degenerate, 1.0, length)[:, None]
    wm[degenerate] = (0.0, 0.0, 1.0)
    return wm
