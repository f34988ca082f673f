"""Rough dielectric (Walter et al. 2007, GGX): reflection and refraction at the boundary of glass or water.

Conventions the integrator must respect:
- ``eta`` (N,) = n_inside / n_outside, the IOR of the medium on the -z side over the +z side (glass in air: 1.5).
  wo may be on EITHER side: wo_z > 0 is outside, wo_z < 0 is inside (the ray travels in the glass). Internally each
  row is mirrored to the "wo-up" frame (wo' = s wo, s = sign(wo_z), +1 for wo_z = 0) where the relative index seen
  from wo is etap = eta for s = +1 and 1 / eta for s = -1; wi is mirrored back.
- Radiance transport: the BTDF carries the (n_o / n_i)² = 1 / etap² factor of radiance crossing an interface, so a
  transmitted sample's weight is G2/G1 / etap² (x 1/2.25 entering glass from air, x 2.25 leaving it).
  The energy (flux) form, which obeys R + T <= 1, is weight * etap² on transmitted rows (``radiance_scale``).
  Generalised reciprocity: f(wo, wi) / n_o² = f(wi, wo) / n_i², n_o and n_i the indices on wo's and wi's sides.
- Delta rows: alpha < microfacet.ALPHA_DELTA, or |eta - 1| < ETA_ONE_EPS (an index-matched interface: the rough
  model would lose energy to G2 with nothing to scatter it). They are smooth glass: the lobe is chosen with
  P(reflect) = F(cos θo), weight 1 for reflection and 1 / etap² for transmission (exact), pdf = 0, is_delta = True;
  eval_f and pdf return 0 for them. Index-matched rows pass straight through: wi = -wo exactly, weight 1 / etap²
  (exactly 1 at eta = 1: the interface is invisible).

Rough BSDF, with the generalised half vector wm = ±normalize(wo' + etap wi') faced to +z (= the half vector for
reflection), D, G2 from microfacet.py and F = fresnel_dielectric(wo'.wm, etap):
    f_r = D G2 F / (4 |cos θo| |cos θi|)
    f_t = D G2 (1 - F) |wi'.wm| (wo'.wm) / (|cos θo| |cos θi| (wo'.wm + etap wi'.wm)²)                   [sr⁻¹]
Sampling: wm ~ D_wo (visible normals from wo'), reflect if u_lobe < F else refract. Solid-angle pdfs
    p_r = D_wo(wm) F / (4 wo'.wm),   p_t = D_wo(wm) (1 - F) etap² |wi'.wm| / (wo'.wm + etap wi'.wm)²,
so weights are G2/G1 (reflection) and G2/G1 / etap² (transmission). Microfacets that reflect wo to the other side
or refract it back to wo's side give lost samples (weight 0, pdf 0); pdf() is 0 there too, so the pdf integrates
over the sphere to 1 - P(lost). Total internal reflection makes F = 1: the lobe reflects with probability 1.
"""
import numpy as np

from ..vec import dot, normalize
from . import microfacet as mf
from .fresnel import fresnel_dielectric, reflect, refract

ETA_ONE_EPS = 1e-4     # |eta - 1| below this: the interface is treated as smooth (index-matched, invisible)
_TINY = 1e-300


def is_delta(alpha, eta):
    """Rows whose lobe is a delta (smooth glass); (N,) bool."""
    return mf.is_smooth(alpha) | (np.abs(np.asarray(eta, np.float64) - 1.0) < ETA_ONE_EPS)


def _up_frame(eta, wo):
    """Sign s (N,) mirroring wo to wo_z >= 0, and the relative index etap (N,) seen from wo's side."""
    s = np.where(wo[:, 2] < 0.0, -1.0, 1.0)
    eta = np.asarray(eta, np.float64)
    return s, np.where(s > 0.0, eta, 1.0 / eta)


def radiance_scale(eta, wo, wi):
    """Factor (n_o / n_i)² (N,) the radiance weight carries: 1 for reflection, 1 / etap² for transmission.

    Dividing a transmitted weight by it gives the energy (importance) weight; used by the furnace tests.
    """
    s, etap = _up_frame(eta, wo)
    # compare signs, not a product of z's (denormals underflow); -0.0 counts as below for wo_z = 0 (wi = -wo)
    transmit = np.where(s > 0.0, np.signbit(wi[:, 2]), wi[:, 2] > 0.0)
    return np.where(transmit, 1.0 / (etap * etap), 1.0)


def _half_vector(etap, wo_u, wi_u):
    """Generalised half vector faced to +z, and masks (reflect, valid) for up-frame directions; see module doc."""
    reflect_ = wi_u[:, 2] > 0.0
    transmit = wi_u[:, 2] < 0.0
    h = wo_u + np.where(reflect_, 1.0, etap)[:, None] * wi_u
    wm = normalize(h)
    wm = wm * np.where(wm[:, 2] < 0.0, -1.0, 1.0)[:, None]
    cos_om, cos_im = dot(wo_u, wm), dot(wi_u, wm)
    # microfacets seen from behind by either direction carry no light (Walter's chi+ factors)
    valid = (reflect_ | transmit) & (wm[:, 2] > 0.0) & (cos_om > 0.0) & np.where(reflect_, cos_im > 0.0, cos_im < 0.0)
    return wm, cos_om, cos_im, reflect_, valid


def _transmit_jacobian(etap, cos_om, cos_im):
    """|d wm / d wi| = etap² |wi.wm| / (wo.wm + etap wi.wm)² for refraction (N,)."""
    den = cos_om + etap * cos_im
    return etap * etap * np.abs(cos_im) / np.maximum(den * den, _TINY)


def eval_f(alpha, eta, wo, wi):
    """BSDF value f(wo, wi) (N, 3) in sr⁻¹ (grey: the same in every channel), radiance form, no cosine.

    alpha (N,) GGX width, eta (N,) n_inside / n_outside, wo and wi (N, 3) unit on either side.
    0 on delta rows, for wi_z = 0, and for back-facing generalised half vectors.
    """
    s, etap = _up_frame(eta, wo)
    wo_u, wi_u = wo * s[:, None], wi * s[:, None]
    wm, cos_om, cos_im, refl, valid = _half_vector(etap, wo_u, wi_u)
    valid &= ~is_delta(alpha, eta)
    F = fresnel_dielectric(cos_om, etap)
    dg = mf.ggx_d(alpha, wm) * mf.smith_g2_div_cos(alpha, wo_u, wi_u)
    den = cos_om + etap * cos_im
    f_t = dg * (1.0 - F) * np.abs(cos_im) * cos_om / np.maximum(den * den, _TINY)
    f = np.where(refl, 0.25 * dg * F, f_t)
    return np.repeat(np.where(valid, f, 0.0)[:, None], 3, axis=1)


def pdf(alpha, eta, wo, wi):
    """Solid-angle pdf (N,) of ``sample`` producing wi, over the whole sphere (p_r above, p_t below wo's side).

    0 on delta rows, for back-facing half vectors and for the directions of lost samples.
    """
    s, etap = _up_frame(eta, wo)
    wo_u, wi_u = wo * s[:, None], wi * s[:, None]
    wm, cos_om, cos_im, refl, valid = _half_vector(etap, wo_u, wi_u)
    valid &= ~is_delta(alpha, eta)
    F = fresnel_dielectric(cos_om, etap)
    d_g1 = mf.ggx_d(alpha, wm) * mf.smith_g1_div_cos(alpha, wo_u)         # D_wo(wm) / (wo'.wm)
    p_r = 0.25 * d_g1 * F
    p_t = d_g1 * cos_om * (1.0 - F) * _transmit_jacobian(etap, cos_om, cos_im)
    return np.where(valid, np.where(refl, p_r, p_t), 0.0)


def _sample_smooth(etap, wo_u, u_lobe):
    """Smooth glass in the up frame: (wi_u, weight (N,), reflected (N,) bool)."""
    R = fresnel_dielectric(wo_u[:, 2], etap)
    refl = u_lobe < R
    n = np.broadcast_to(np.array([0.0, 0.0, 1.0]), wo_u.shape)
    wt, _ = refract(wo_u, n, etap)
    wi_u = np.where(refl[:, None], wo_u * np.array([-1.0, -1.0, 1.0]), normalize(wt))
    return wi_u, np.where(refl, 1.0, 1.0 / (etap * etap)), refl


def _sample_rough(alpha, etap, wo_u, u_lobe, u):
    """Rough dielectric in the up frame: (wi_u, weight (N,), pdf (N,))."""
    wm = mf.sample_vndf(alpha, wo_u, u)
    cos_om = dot(wo_u, wm)
    F = fresnel_dielectric(cos_om, etap)
    refl = u_lobe < F                              # F = 1 under total internal reflection: always reflect
    wr = normalize(reflect(wo_u, wm))
    wt, ok_t = refract(wo_u, wm, etap)
    wt = normalize(wt)
    wi_u = np.where(refl[:, None], wr, wt)
    ok = np.where(refl, wr[:, 2] > 0.0, ok_t & (wt[:, 2] < 0.0))
    cos_im = dot(wi_u, wm)
    d_g1 = mf.ggx_d(alpha, wm) * mf.smith_g1_div_cos(alpha, wo_u)
    p = np.where(refl, 0.25 * d_g1 * F, d_g1 * cos_om * (1.0 - F) * _transmit_jacobian(etap, cos_om, cos_im))
    weight = mf.g2_over_g1(alpha, wo_u, wi_u) * np.where(refl, 1.0, 1.0 / (etap * etap))
    return wi_u, np.where(ok, weight, 0.0), np.where(ok, p, 0.0)


def sample(alpha, eta, wo, u_lobe, u):
    """Sample reflection or refraction; u_lobe (N,) picks the lobe by Fresnel, u (N, 2) the microfacet normal.

    alpha (N,), eta (N,) n_inside / n_outside, wo (N, 3) unit on either side, samples in [0, 1) (float32 or 64).
    Returns (wi (N, 3) unit, weight (N, 3) = f |cos θi| / pdf (radiance form, grey), pdf (N,) per sr,
    is_delta (N,) bool). See the module docstring for the delta, lost-sample and radiance-scaling conventions.
    """
    u_lobe = np.asarray(u_lobe, np.float64)
    u = np.asarray(u, np.float64)
    s, etap = _up_frame(eta, wo)
    wo_u = wo * s[:, None]
    delta = is_delta(alpha, eta)
    wi_u, weight, pdf_out = np.empty_like(wo_u), np.empty(len(wo)), np.zeros(len(wo))
    d_idx, r_idx = np.flatnonzero(delta), np.flatnonzero(~delta)     # each path runs on its own rows only
    wi_u[d_idx], weight[d_idx], _ = _sample_smooth(etap[d_idx], wo_u[d_idx], u_lobe[d_idx])
    alpha_r = np.broadcast_to(np.asarray(alpha, np.float64), delta.shape)[r_idx]
    wi_u[r_idx], weight[r_idx], pdf_out[r_idx] = _sample_rough(alpha_r, etap[r_idx], wo_u[r_idx], u_lobe[r_idx],
                                                               u[r_idx])
    wi = wi_u * s[:, None]
    matched = np.abs(np.asarray(eta, np.float64) - 1.0) < ETA_ONE_EPS
    wi[matched] = -wo[matched]
    weight[matched] = 1.0 / (etap[matched] * etap[matched])          # exactly 1 at eta = 1
    return wi, np.repeat(weight[:, None], 3, axis=1), pdf_out, delta
