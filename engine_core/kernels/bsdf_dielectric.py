"""The rough or smooth dielectric (glass) lobe per row: bsdfs/dielectric.py in compiled form (Walter et al. 2007).

eta = n_inside / n_outside; wo on either side: each row is mirrored to the "wo-up" frame (wo' = s wo, s = sign wo_z,
+1 for wo_z = 0) where the relative index seen from wo is etap = eta (s = +1) or 1 / eta (s = -1). With the
generalised half vector wm = ±normalize(wo' + etap wi') faced to +z, F = F_dielectric(wo'.wm, etap):

    f_r = D G2 F / (4 |cos θo| |cos θi|)                                                              [sr⁻¹]
    f_t = D G2 (1 - F) |wi'.wm| (wo'.wm) / (|cos θo| |cos θi| (wo'.wm + etap wi'.wm)²)               [sr⁻¹]
    p_r = D_wo(wm) F / (4 wo'.wm),  p_t = D_wo(wm) (1 - F) etap² |wi'.wm| / (wo'.wm + etap wi'.wm)²  [sr⁻¹ of wi]

Radiance form: a transmitted sample's weight carries 1 / etap². Delta rows (alpha < ALPHA_DELTA or
|eta - 1| < ETA_ONE_EPS) reflect with probability F(cos θo) (weight 1) or refract (weight 1 / etap²), pdf 0;
index-matched rows pass straight through (wi = -wo). f and pdf are 0 on delta rows.
"""
from .bsdf_microfacet import (ALPHA_DELTA, fresnel_dielectric, g2_over_g1, ggx_d, ndot, nnormalize, reflect, refract,
                              sample_vndf, smith_g1_div_cos, smith_g2_div_cos)
from .jit import kernel

ETA_ONE_EPS = 1e-4     # dielectric.ETA_ONE_EPS
_TINY = 1e-300


@kernel
def is_delta(alpha, eta):
    """A smooth (or index-matched) glass row: only sampling reaches it."""
    return alpha < ALPHA_DELTA or abs(eta - 1.0) < ETA_ONE_EPS


@kernel
def _up_frame(eta, wo):
    """(s, etap): the sign mirroring wo to wo_z >= 0 and the relative index seen from wo's side."""
    s = -1.0 if wo[2] < 0.0 else 1.0
    return s, (eta if s > 0.0 else 1.0 / eta)


@kernel
def _half_vector(etap, wo_u, wi_u):
    """(wm, cos_om, cos_im, reflect, valid) for up-frame directions (dielectric._half_vector)."""
    reflect_ = wi_u[2] > 0.0
    transmit = wi_u[2] < 0.0
    k = 1.0 if reflect_ else etap
    wm = nnormalize((wo_u[0] + k * wi_u[0], wo_u[1] + k * wi_u[1], wo_u[2] + k * wi_u[2]))
    if wm[2] < 0.0:
        wm = (-wm[0], -wm[1], -wm[2])
    cos_om, cos_im = ndot(wo_u, wm), ndot(wi_u, wm)
    valid = ((reflect_ or transmit) and wm[2] > 0.0 and cos_om > 0.0
             and ((cos_im > 0.0) if reflect_ else (cos_im < 0.0)))
    return wm, cos_om, cos_im, reflect_, valid


@kernel
def _transmit_jacobian(etap, cos_om, cos_im):
    """|d wm / d wi| = etap² |wi.wm| / (wo.wm + etap wi.wm)² for refraction."""
    den = cos_om + etap * cos_im
    return etap * etap * abs(cos_im) / max(den * den, _TINY)


@kernel
def glass_eval(alpha, eta, wo, wi):
    """(f, pdf): the glass BSDF value f(wo, wi) (grey, sr⁻¹, radiance form, no cosine) and the solid-angle pdf of
    ``glass_sample`` producing wi (dielectric.eval_f and dielectric.pdf). 0 on delta rows and invalid half vectors."""
    s, etap = _up_frame(eta, wo)
    wo_u = (wo[0] * s, wo[1] * s, wo[2] * s)
    wi_u = (wi[0] * s, wi[1] * s, wi[2] * s)
    wm, cos_om, cos_im, refl, valid = _half_vector(etap, wo_u, wi_u)
    if not valid or is_delta(alpha, eta):
        return 0.0, 0.0
    F = fresnel_dielectric(cos_om, etap)
    d = ggx_d(alpha, wm)
    d_g1 = d * smith_g1_div_cos(alpha, wo_u)
    if refl:
        return 0.25 * (d * smith_g2_div_cos(alpha, wo_u, wi_u)) * F, 0.25 * d_g1 * F
    dg = d * smith_g2_div_cos(alpha, wo_u, wi_u)
    den = cos_om + etap * cos_im
    f_t = dg * (1.0 - F) * abs(cos_im) * cos_om / max(den * den, _TINY)
    return f_t, d_g1 * cos_om * (1.0 - F) * _transmit_jacobian(etap, cos_om, cos_im)


@kernel
def _sample_smooth(etap, wo_u, u_lobe):
    """Smooth glass in the up frame: (wi_u, weight): reflect with probability F(cos θo), else refract."""
    if u_lobe < fresnel_dielectric(wo_u[2], etap):
        return (-wo_u[0], -wo_u[1], wo_u[2]), 1.0
    wt, _ = refract(wo_u, (0.0, 0.0, 1.0), etap)
    return nnormalize(wt), 1.0 / (etap * etap)


@kernel
def _sample_rough(alpha, etap, wo_u, u_lobe, u0, u1):
    """Rough glass in the up frame: (wi_u, weight, pdf); wm ~ D_wo, reflect if u_lobe < F(wo'.wm) else refract;
    a reflection below or a refraction above the surface is lost (weight 0, pdf 0)."""
    wm = sample_vndf(alpha, wo_u, u0, u1)
    cos_om = ndot(wo_u, wm)
    F = fresnel_dielectric(cos_om, etap)
    refl = u_lobe < F
    if refl:
        wi_u = nnormalize(reflect(wo_u, wm))
        ok = wi_u[2] > 0.0
    else:
        wt, ok_t = refract(wo_u, wm, etap)
        wi_u = nnormalize(wt)
        ok = ok_t and wi_u[2] < 0.0
    if not ok:
        return wi_u, 0.0, 0.0
    d_g1 = ggx_d(alpha, wm) * smith_g1_div_cos(alpha, wo_u)
    if refl:
        return wi_u, g2_over_g1(alpha, wo_u, wi_u) * 1.0, 0.25 * d_g1 * F
    cos_im = ndot(wi_u, wm)
    p = d_g1 * cos_om * (1.0 - F) * _transmit_jacobian(etap, cos_om, cos_im)
    return wi_u, g2_over_g1(alpha, wo_u, wi_u) * (1.0 / (etap * etap)), p


@kernel
def glass_sample(alpha, eta, wo, u_lobe, u0, u1):
    """(wi, weight (grey) = f |cos θi| / pdf, pdf per sr, is_delta) of the glass lobe (dielectric.sample);
    u_lobe picks reflection or refraction by Fresnel, (u0, u1) the microfacet normal."""
    s, etap = _up_frame(eta, wo)
    wo_u = (wo[0] * s, wo[1] * s, wo[2] * s)
    delta = is_delta(alpha, eta)
    if abs(eta - 1.0) < ETA_ONE_EPS:        # index-matched: the interface is invisible
        return (-wo[0], -wo[1], -wo[2]), 1.0 / (etap * etap), 0.0, True
    if delta:
        wi_u, weight = _sample_smooth(etap, wo_u, u_lobe)
        pdf = 0.0
    else:
        wi_u, weight, pdf = _sample_rough(alpha, etap, wo_u, u_lobe, u0, u1)
    return (wi_u[0] * s, wi_u[1] * s, wi_u[2] * s), weight, pdf, delta
