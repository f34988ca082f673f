"""Fresnel reflectance and Snell's law: the fraction of light a smooth interface (or one microfacet) reflects.

Convention used by every dielectric in Kajiya: ``eta`` = n_inside / n_outside, the relative index of refraction of
the medium on the -z side (the inside, below the normal) over the medium on the +z side (the outside, where the
normal points). Glass in air has eta = 1.5. A direction with cos < 0 is inside, and sees the interface with
relative index 1 / eta.
"""
import numpy as np

from ..vec import dot


def fresnel_dielectric(cos_i, eta):
    """Unpolarised Fresnel reflectance of a smooth dielectric interface; (N,) in [0, 1].

    F = (r_s² + r_p²) / 2 with, for eta' = n_t / n_i seen from the incident side,
        r_s = (cos_i - eta' cos_t) / (cos_i + eta' cos_t),   r_p = (eta' cos_i - cos_t) / (eta' cos_i + cos_t),
        cos_t = sqrt(1 - (1 - cos_i²) / eta'²)                                   (Snell's law)
    cos_i (N,): cosine between the incident direction (pointing away from the surface) and the normal; cos_i < 0 means
    the direction is inside, so it is flipped and eta' = 1 / eta. eta (N,): n_inside / n_outside, > 0.
    Extremes: total internal reflection (sin² t >= 1) gives exactly 1; cos_i = 0 gives 1; eta = 1 gives 0 except at
    exactly grazing incidence; eta = 1e3 gives ~0.996 at normal incidence. Finite for every finite input.
    """
    cos_i = np.asarray(cos_i, np.float64)
    eta = np.asarray(eta, np.float64)
    inside = cos_i < 0.0
    c_i = np.minimum(np.abs(cos_i), 1.0)
    etap = np.where(inside, 1.0 / eta, eta)
    g2 = etap * etap - 1.0 + c_i * c_i             # = etap² cos² t; written so that eta = 1 gives cos t = cos i
    tir = g2 <= 0.0
    c_t = np.sqrt(np.maximum(0.0, g2)) / etap
    # denominators are 0 only when c_i = c_t = 0, which is the TIR branch; guard it so np.where never sees 0/0
    den_s = np.where(tir, 1.0, c_i + etap * c_t)
    den_p = np.where(tir, 1.0, etap * c_i + c_t)
    r_s = (c_i - etap * c_t) / den_s
    r_p = (etap * c_i - c_t) / den_p
    return np.where(tir, 1.0, np.clip(0.5 * (r_s * r_s + r_p * r_p), 0.0, 1.0))


def fresnel_schlick(F0, cos_theta):
    """Schlick's approximation F = F0 + (1 - F0)(1 - cos)^5; (N, 3) from F0 (N, 3) and cos (N,).

    cos is clipped to [0, 1] (cos <= 0 gives F = 1, grazing). Used by the Principled metallic lobe with
    F0 = base color; F0 = 1 gives exactly 1 at every angle.
    """
    m = 1.0 - np.clip(np.asarray(cos_theta, np.float64), 0.0, 1.0)
    m2 = m * m
    F0 = np.asarray(F0, np.float64)
    return F0 + (1.0 - F0) * (m2 * m2 * m)[:, None]


def f0_from_eta(eta):
    """Normal-incidence reflectance ((eta - 1) / (eta + 1))² of a dielectric; (N,)."""
    eta = np.asarray(eta, np.float64)
    r = (eta - 1.0) / (eta + 1.0)
    return r * r


def reflect(w, m):
    """Mirror w (N, 3) about the unit normal m (N, 3): 2 (w.m) m - w; both point away from the surface."""
    return 2.0 * dot(w, m)[:, None] * m - w


def refract(w, m, etap):
    """Snell refraction of w (N, 3, pointing away from the surface, w.m > 0) through the unit normal m (N, 3).

    etap (N,): n_t / n_i, the index on the far side of m over the index on w's side.
    Returns (wt (N, 3), ok (N,) bool): wt = -w / etap + (cos_i / etap - cos_t) m points into the far side, unit
    length; ok is False under total internal reflection, where wt is the finite (unused) grazing direction.
    """
    cos_i = dot(w, m)
    g2 = etap * etap - 1.0 + cos_i * cos_i         # = etap² cos² t, exact for etap = 1
    ok = g2 > 0.0
    cos_t = np.sqrt(np.maximum(0.0, g2)) / etap
    wt = -w / etap[:, None] + (cos_i / etap - cos_t)[:, None] * m
    return wt, ok
