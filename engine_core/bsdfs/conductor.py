"""GGX conductor: the Principled BSDF's metallic lobe, one reflection off an opaque rough metal.

    f(wo, wi) = D(wm) G2(wo, wi) F(wo.wm) / (4 |cos θo| |cos θi|),   wm = normalize(wo + wi)     [sr⁻¹]

with GGX D and height-correlated Smith G2 (microfacet.py) and Schlick's F from F0 = base color (fresnel.py).
Single scattering only: at high roughness light that would bounce between microfacets is lost (albedo < 1).

Sides: the lobe is ONE-SIDED in the given frame. f, pdf and sample are nonzero only for wo_z > 0 and wi_z > 0; the
integrator turns the shading frame toward wo (two-sided surfaces) before calling. Rows with wo_z <= 0 return f = 0,
pdf = 0 and sample weight 0.

Sampling draws a visible normal wm ~ D_wo (microfacet.sample_vndf) and reflects wo about it; the pdf of wi is
D_wo(wm) / (4 wo.wm) per steradian. A reflected direction below the horizon is a lost sample (weight 0, pdf 0):
pdf(wo, wi) is 0 there too, so it integrates to 1 - P(lost) over the sphere, where P(lost) = the D_wo-measure of
the normals that reflect wo downward. Below microfacet.ALPHA_DELTA the lobe is a perfect mirror: sample returns
wi = (-wo_x, -wo_y, wo_z), weight = F(cos θo), pdf = 0, is_delta = True, and eval_f / pdf return 0 for it.
"""
import numpy as np

from ..vec import dot, normalize
from . import microfacet as mf
from .fresnel import fresnel_schlick, reflect


def eval_f(alpha, F0, wo, wi):
    """BSDF value f(wo, wi) (N, 3) in sr⁻¹, without the cosine; 0 off the upper hemisphere and on delta rows.

    alpha (N,) GGX width; F0 (N, 3) normal-incidence reflectance in [0, 1]; wo, wi (N, 3) unit, local frame.
    Finite at grazing: G2 / (|cos o| |cos i|) is evaluated as one stable ratio (microfacet.smith_g2_div_cos).
    """
    ok = (wo[:, 2] > 0.0) & (wi[:, 2] > 0.0) & ~mf.is_smooth(alpha)
    wm = normalize(wo + wi)
    F = fresnel_schlick(F0, dot(wo, wm))
    scalar = 0.25 * mf.ggx_d(alpha, wm) * mf.smith_g2_div_cos(alpha, wo, wi)
    return F * np.where(ok, scalar, 0.0)[:, None]


def pdf(alpha, wo, wi):
    """Solid-angle pdf (N,) of ``sample`` producing wi: D_wo(wm) / (4 wo.wm) = D(wm) G1(wo) / (4 cos θo).

    0 where wo_z <= 0, wi_z <= 0 (lost samples) or the row is a delta (mirror) row.
    """
    ok = (wo[:, 2] > 0.0) & (wi[:, 2] > 0.0) & ~mf.is_smooth(alpha)
    wm = normalize(wo + wi)
    return np.where(ok, 0.25 * mf.ggx_d(alpha, wm) * mf.smith_g1_div_cos(alpha, wo), 0.0)


def sample(alpha, F0, wo, u_lobe, u):
    """Importance-sample wi by reflecting wo about a visible GGX normal.

    alpha (N,); F0 (N, 3); wo (N, 3); u_lobe (N,) unused (kept so every lobe has the same signature);
    u (N, 2) in [0, 1). Returns (wi (N, 3) unit, weight (N, 3) = f |cos θi| / pdf, pdf (N,) per sr,
    is_delta (N,) bool).
    Rough rows: weight = F(wo.wm) G2(wo, wi) / G1(wo) <= F, exact and finite down to cos θo = 0.
    Delta rows (alpha < ALPHA_DELTA): the mirror direction, weight = F(cos θo), pdf = 0, is_delta = True.
    Rows with wo_z <= 0 and lost samples (wi below the horizon): weight 0, pdf 0, wi finite and unit.
    """
    smooth = mf.is_smooth(alpha)
    front = wo[:, 2] > 0.0
    wo_up = np.concatenate([wo[:, :2], np.abs(wo[:, 2:3])], axis=-1)
    wm = mf.sample_vndf(alpha, wo_up, u)
    wi_rough = normalize(reflect(wo, wm))
    ok_rough = front & (wi_rough[:, 2] > 0.0) & ~smooth
    w_rough = fresnel_schlick(F0, dot(wo, wm)) * np.where(ok_rough, mf.g2_over_g1(alpha, wo, wi_rough), 0.0)[:, None]
    pdf_rough = np.where(ok_rough, 0.25 * mf.ggx_d(alpha, wm) * mf.smith_g1_div_cos(alpha, wo), 0.0)

    wi_mirror = wo * np.array([-1.0, -1.0, 1.0])
    w_mirror = fresnel_schlick(F0, wo[:, 2]) * front[:, None]

    wi = np.where(smooth[:, None], wi_mirror, wi_rough)
    weight = np.where(smooth[:, None], w_mirror, w_rough)
    pdf_out = np.where(smooth, 0.0, pdf_rough)
    return wi, weight, pdf_out, smooth.copy()
