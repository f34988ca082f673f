"""How the lobes of a Principled BSDF share energy at a vertex, seen from wo (all per row, before any sampling):

    Multiscatter GGX   each rough GGX lobe x s(cos θo) (albedo.multiscatter_scale; glass: 1 / E_glass)
    specular layer     the diffuse base keeps 1 - max_c A_spec,   A_spec = tint E_F(cos θo, r, eta) s
    coat               every lobe below keeps (1 - max_c A_coat) x mix(1, tint^(1 / cos θt), w),
                       A_coat = w E_F(cos θo, r_c, eta_c) s_c,  θt the refracted angle inside the coat

A layer takes from the layers below exactly its directional albedo (what it reflects), so a stack of white layers
over a white base reflects everything, as Cycles layers its Principled BSDF (closure layering by albedo). The coat's
tint is absorption along the path through the coat: tint^(1 / cos θt) per pass, as Cycles applies it.
Smooth layers (alpha < 1e-4) use the exact Fresnel F(cos θo) for their albedo and a scale of exactly 1.
"""
import numpy as np

from ..vec import take
from . import albedo, dielectric
from . import microfacet as mf
from .fresnel import f0_from_eta, fresnel_dielectric


def energy_scale(cos_o, alpha, multiscatter, f_avg):
    """(N, 3) Multiscatter GGX scale s(cos θo) (albedo.multiscatter_scale) where the lobe asks for it and is rough,
    exactly 1 elsewhere (single scattering, deltas). f_avg() gives the lobe's mean Fresnel (N, 3), on demand."""
    scale = np.ones((len(cos_o), 3))
    rows = np.flatnonzero((multiscatter > 0) & ~mf.is_smooth(alpha))
    if len(rows):
        scale[rows] = albedo.multiscatter_scale(cos_o[rows], np.sqrt(alpha[rows]), take(f_avg(), rows))
    return scale


def glass_scale(wo_z, alpha, eta, multiscatter):
    """(N,) Multiscatter GGX glass: 1 / E_glass(|cos θo|) on rough rows that ask for it (R + T = 1 in the energy
    form, as an ideal dielectric), 1 elsewhere. wo_z (N,) in the glass frame (outward normal): its sign picks the
    relative index (inside: 1 / eta)."""
    scale = np.ones(len(alpha))
    rows = np.flatnonzero((multiscatter > 0) & ~dielectric.is_delta(alpha, eta))
    if len(rows):
        etap = np.where(wo_z[rows] >= 0.0, eta[rows], 1.0 / eta[rows])
        E = albedo.glass_albedo(np.abs(wo_z[rows]), np.sqrt(alpha[rows]), etap)
        scale[rows] = 1.0 / np.maximum(E, 1e-3)
    return scale


def dielectric_layer(cos_o, weight, alpha, eta, multiscatter):
    """A dielectric reflection layer (the specular layer, the coat): (A (N, 3), s (N, 3)), its directional albedo
    A = weight E_F(cos θo) s and its Multiscatter scale s. Smooth rows: A = weight F(cos θo) exactly, s = 1.
    weight (N, 3) the layer's tint x weight; eta (N,) its IOR relative to the outside (< 1 is mirrored)."""
    f0 = f0_from_eta(np.where(eta >= 1.0, eta, 1.0 / eta))
    scale = energy_scale(cos_o, alpha, multiscatter, lambda: weight * albedo.fresnel_avg(f0)[:, None])
    E_F = fresnel_dielectric(cos_o, eta)
    rough = np.flatnonzero(~mf.is_smooth(alpha))
    if len(rough):
        E_F[rough] = albedo.dielectric_albedo(cos_o[rough], np.sqrt(alpha[rough]), f0[rough])
    return E_F[:, None] * weight * scale, scale


def below_layer(layer_albedo):
    """(N, 1) what a layer leaves to the lobes below it: 1 - max_c A, in [0, 1]."""
    return (1.0 - np.minimum(layer_albedo.max(axis=1), 1.0))[:, None]


def coat_transmittance(cos_o, coat, tint, eta):
    """(N, 3) mix(1, tint^(1 / cos θt), w): the coat's absorption of the light reaching the layers below, with w
    = the coat's weight (max over channels of ``coat``), tint (N, 3) in [0, 1], cos θt from Snell's law inside the
    coat of relative IOR eta (N,). Exactly 1 where the tint is white."""
    w = np.clip(coat.max(axis=1), 0.0, 1.0)[:, None]
    etap = np.where(eta >= 1.0, eta, 1.0 / eta)
    cos_t = np.sqrt(np.clip(1.0 - (1.0 - cos_o * cos_o) / (etap * etap), 1e-4, 1.0))[:, None]
    white = np.all(tint >= 1.0, axis=1, keepdims=True)
    absorbed = np.power(np.clip(tint, 0.0, 1.0), 1.0 / cos_t)
    return np.where(white, 1.0, 1.0 + w * (absorbed - 1.0))
