"""The Lambertian lobe: f = rho / pi on the side of the (two-sided) surface that wo is on.

Blender's Diffuse BSDF at roughness 0 and a Principled BSDF with Specular IOR Level 0, metallic 0 and no
transmission reduce to it.
"""
import numpy as np

from ..vec import dot, normalize
from ..sampling.warps import INV_PI, cosine_hemisphere_pdf, sample_cosine_hemisphere, to_world


def eval_f(albedo, n, wo, wi):
    """f(wo, wi) in sr⁻¹, (N, 3): rho / pi when wo and wi are on the same side of n, else 0."""
    same = (dot(n, wo) * dot(n, wi)) > 0.0
    return albedo * (INV_PI * same)[:, None]


def pdf(n, wo, wi):
    """Solid-angle pdf of ``sample``: |cos theta_i| / pi on wo's side, 0 elsewhere; (N,)."""
    cos_o = dot(n, wo)
    cos_i = dot(n, wi)
    return np.where(cos_o * cos_i > 0.0, cosine_hemisphere_pdf(np.abs(cos_i)), 0.0)


def sample(albedo, n, u):
    """Cosine-weighted wi about n (n already faces wo); returns (wi (N,3), weight (N,3), pdf (N,)).

    weight = f |cos theta_i| / pdf = rho exactly: the estimator's m_i for a diffuse vertex.
    """
    local = sample_cosine_hemisphere(u)
    wi = normalize(to_world(local, n))
    return wi, np.array(albedo, np.float64, copy=True), cosine_hemisphere_pdf(local[:, 2])
