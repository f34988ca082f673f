"""Tabulate the directional albedo of single-scattering GGX reflection, for multiple-scattering energy compensation.

    ./kajiya python tools/make_ggx_tables.py        -> engine_core/bsdfs/ggx_albedo.npz (seconds, deterministic)

    E(mu, r)      = ∫ f_ss(wo, wi) cos θi dωi with F = 1                 (what one bounce off the microfacets keeps)
    E_F(mu, r, F0) = the same with the dielectric Fresnel F(wo.wm, eta),  eta = (1 + sqrt F0) / (1 - sqrt F0)
    E_avg(r)      = 2 ∫ E(mu, r) mu dmu                                   (its cosine-weighted hemispherical mean)
    F_avg(F0)     = 2 ∫ F(mu, eta) mu dmu                                 (the dielectric's mean Fresnel)
    E_glass(mu, r, F0, side) = ∫ (f_r + f_t) cos θi dωi in the energy form (R + T; transmission without the
                    radiance factor 1/etap²), seen from outside (side 0, etap = eta >= 1) or inside (side 1,
                    etap = 1/eta, with total internal reflection); F0 up to 0.25 (eta 3)

mu = cos θo, r = Blender's roughness (alpha = r²). Each albedo is the mean of the sampling weight G2/G1 · F over a
deterministic K x K midpoint grid of visible-normal samples (the integrand is smooth in that parametrisation, so the
grid error is ~1e-5: the script prints the white-furnace check E <= 1 and the change from K/2). The tables are
inputs of the BSDFs (engine_core/bsdfs/albedo.py), not test references: the tests check the compensated lobes in
furnaces (white metal = 1) and against Cycles' renders.
"""
import pathlib
import sys
import time

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from engine_core.bsdfs import microfacet as mf  # noqa: E402
from engine_core.bsdfs.fresnel import fresnel_dielectric, reflect, refract  # noqa: E402

N_MU, N_ROUGH, N_F0 = 33, 33, 17
N_GLASS_ROUGH, N_GLASS_F0 = 17, 9
GLASS_SQRT_F0_MAX = 0.5                                  # F0 0.25: eta 3
OUT = REPO / "engine_core" / "bsdfs" / "ggx_albedo.npz"


def grids():
    mu = np.linspace(0.0, 1.0, N_MU)
    mu[0] = 1e-4                                         # grazing: the limit, finite
    rough = np.linspace(0.0, 1.0, N_ROUGH)
    f0 = np.linspace(0.0, 1.0, N_F0) ** 2                # denser near 0, where dielectrics live (F0 0.04)
    f0[-1] = 0.98
    return mu, rough, f0


def eta_of_f0(f0):
    s = np.sqrt(np.asarray(f0, np.float64))
    return (1.0 + s) / (1.0 - s)


def albedos(mu, rough, f0, k):
    """(E (M, R), E_F (M, R, F)) by the midpoint rule on a k x k grid of visible-normal samples."""
    g = (np.arange(k) + 0.5) / k
    u = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    etas = eta_of_f0(f0)
    E = np.zeros((len(mu), len(rough)))
    EF = np.zeros((len(mu), len(rough), len(f0)))
    for i, m in enumerate(mu):
        wo1 = np.array([np.sqrt(1.0 - m * m), 0.0, m])
        for j, r in enumerate(rough):
            alpha = np.full(len(u), max(r * r, mf.ALPHA_DELTA))
            wo = np.broadcast_to(wo1, (len(u), 3))
            wm = mf.sample_vndf(alpha, wo, u)
            wi = reflect(wo, wm)
            up = wi[:, 2] > 0.0
            w = np.where(up, mf.g2_over_g1(alpha, wo, wi), 0.0)
            cos_h = np.clip(np.sum(wo * wm, axis=1), 0.0, 1.0)
            E[i, j] = w.mean()
            for f, eta in enumerate(etas):
                EF[i, j, f] = (w * fresnel_dielectric(cos_h, np.full(len(u), eta))).mean()
    return E, EF


def glass_albedos(mu, rough, sqrt_f0, k):
    """E_glass (M, R, F, 2) by the midpoint rule over visible normals; both branches of each microfacet are summed
    with their Fresnel weights (no lobe choice to sample), energy form."""
    g = (np.arange(k) + 0.5) / k
    u = np.stack(np.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    out = np.zeros((len(mu), len(rough), len(sqrt_f0), 2))
    n = len(u)
    for i, m in enumerate(mu):
        wo = np.broadcast_to(np.array([np.sqrt(1.0 - m * m), 0.0, m]), (n, 3))
        for j, r in enumerate(rough):
            alpha = np.full(n, max(r * r, mf.ALPHA_DELTA))
            wm = mf.sample_vndf(alpha, wo, u)
            cos_om = np.clip(np.sum(wo * wm, axis=1), 0.0, 1.0)
            wr = reflect(wo, wm)
            g_r = np.where(wr[:, 2] > 0.0, mf.g2_over_g1(alpha, wo, wr), 0.0)
            for f, s in enumerate(sqrt_f0):
                eta = (1.0 + s) / (1.0 - s)
                for side, etap in enumerate((eta, 1.0 / eta)):
                    etap_n = np.full(n, etap)
                    F = fresnel_dielectric(cos_om, etap_n)
                    wt, ok = refract(wo, wm, etap_n)
                    wt = wt / np.maximum(np.linalg.norm(wt, axis=1, keepdims=True), 1e-300)
                    g_t = np.where(ok & (wt[:, 2] < 0.0), mf.g2_over_g1(alpha, wo, wt), 0.0)
                    out[i, j, f, side] = np.mean(F * g_r + (1.0 - F) * g_t)
    return out


def cosine_mean(values, mu):
    """2 ∫ v(mu) mu dmu over [0, 1] by the trapezoid rule on the mu grid (axis 0)."""
    x = mu.copy()
    x[0] = 0.0
    y = values * x.reshape((-1,) + (1,) * (values.ndim - 1))
    return 2.0 * np.trapezoid(y, x, axis=0) if hasattr(np, "trapezoid") else 2.0 * np.trapz(y, x, axis=0)


def main():
    start = time.perf_counter()
    mu, rough, f0 = grids()
    E, EF = albedos(mu, rough, f0, 384)
    E_half, EF_half = albedos(mu, rough, f0, 192)
    fine_mu = np.linspace(0.0, 1.0, 2049)
    fine_mu[0] = 1e-6
    F_avg = np.array([cosine_mean(fresnel_dielectric(fine_mu, np.full(len(fine_mu), eta)), fine_mu)
                      for eta in eta_of_f0(f0)])
    F_avg[0] = 0.0
    g_rough = np.linspace(0.0, 1.0, N_GLASS_ROUGH)
    g_sqrt_f0 = np.linspace(0.0, GLASS_SQRT_F0_MAX, N_GLASS_F0)
    E_glass = glass_albedos(mu, g_rough, g_sqrt_f0, 128)
    E_glass_half = glass_albedos(mu[::4], g_rough[::4], g_sqrt_f0[::4], 64)
    np.savez_compressed(OUT, mu=mu.astype(np.float32), roughness=rough.astype(np.float32), f0=f0.astype(np.float32),
                        E=E.astype(np.float32), E_F=EF.astype(np.float32), E_glass=E_glass.astype(np.float32),
                        E_avg=cosine_mean(E, mu).astype(np.float32), F_avg=F_avg.astype(np.float32))
    print(f"wrote {OUT.relative_to(REPO)} in {time.perf_counter() - start:.1f} s: E in [{E.min():.4f}, {E.max():.6f}]"
          f" (white furnace: <= 1), |E(K) - E(K/2)| <= {np.abs(E - E_half).max():.1e}, "
          f"|E_F(K) - E_F(K/2)| <= {np.abs(EF - EF_half).max():.1e}; E_glass in [{E_glass.min():.4f}, "
          f"{E_glass.max():.6f}] (<= 1), |E_glass(K) - E_glass(K/2)| <= "
          f"{np.abs(E_glass[::4, ::4, ::4] - E_glass_half).max():.1e}")


if __name__ == "__main__":
    main()
