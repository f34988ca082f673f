"""Kajiya's path estimator, one wave of paths at a time.

The seed writes the rendering equation in operator form, I = g eps + g M I, and solves it by the Neumann series
I = g sum_i (M g)^i eps: term i is light that reflected i times. A path of length l is a Monte Carlo sample of term l,

    x_l = (prod_{i=0}^{l} m_i) a / p(omega),    p(omega) = p(omega_0) prod_i p(omega_i, omega_{i+1}),

and one path contributes to every term at once: at each vertex the emission a = Le seen there is weighted by the
running product ``beta`` = prod f |cos| / p of the reflections so far. Symbols in this file:

    beta       running product of m_i / p(omega_i, omega_{i+1}) = f |cos theta_i| / pdf (Russian roulette folded in)
    depth      number of reflections so far = the Neumann term index of the emission picked up at this vertex
    Le         emission eps (radiance, W sr⁻¹ m⁻²) of the surface or of the world where the ray escapes
    visibility an Embree closest-hit query: g(x, x') is the first surface along the ray

Bounces follow Cycles: ``max_bounces = N`` keeps paths of up to N + 1 reflections, so emission is gathered at
vertices 0 .. N + 1 (term indices 0 .. N + 1). Russian roulette after ``rr_depth`` reflections survives with
q = min(1, max_rgb(beta)) and divides beta by q, so the estimator stays unbiased.
"""
from dataclasses import dataclass

import numpy as np

from .. import geometry
from ..bsdfs import diffuse
from ..sampling import rng

# Sample dimensions: 0, 1 are the film jitter; reflection k uses DIM_BOUNCE + DIMS_PER_BOUNCE * k + offset.
DIM_BOUNCE = 2
DIMS_PER_BOUNCE = 4
DIM_BSDF, DIM_RR = 0, 3


@dataclass
class PathSettings:
    max_bounces: int = 8   # Cycles' meaning: up to max_bounces + 1 reflections
    rr_depth: int = 3      # reflections before Russian roulette may end a path


@dataclass
class SceneData:
    """What the estimator reads: the accelerator plus per-triangle and per-material arrays."""
    accel: object              # accel.Accel
    material_idx: np.ndarray   # (T,) int64 material row per scene triangle
    albedo: np.ndarray         # (M, 3) float64
    emission: np.ndarray       # (M, 3) float64
    world_radiance: np.ndarray  # (3,) float64


def radiance(scene, o, d, t_max, keys, settings):
    """Estimate the radiance arriving along each camera ray: L (N, 3) float64, W sr⁻¹ m⁻².

    o, d: (N, 3) float32 rays in the accelerator frame; t_max: (N,) float32 far clip; keys: (N,) uint32 path keys.
    """
    L = np.zeros((len(o), 3))
    beta = np.ones((len(o), 3))
    path = np.arange(len(o))                      # row of L each live ray adds to
    for depth in range(settings.max_bounces + 2):
        hits = scene.accel.intersect(o, d, t_max)
        hit = hits.hit
        # Rays that escape see the world: term `depth` of the series picks up eps = L_world.
        L[path[~hit]] += beta[~hit] * scene.world_radiance
        path, beta, d, keys, hits = path[hit], beta[hit], d[hit], keys[hit], hits.take(hit)
        if len(path) == 0:
            break
        si = geometry.surface_interaction(scene.accel, hits, d, scene.material_idx)
        L[path] += beta * scene.emission[si.material]          # a = Le at vertex `depth`
        if depth == settings.max_bounces + 1:
            break
        # Reflect: sample omega_{i+1} from the BSDF; m_i / p = f |cos| / pdf = rho for a Lambertian vertex.
        dim = DIM_BOUNCE + DIMS_PER_BOUNCE * depth
        wi, weight, _pdf = diffuse.sample(scene.albedo[si.material], si.ng, rng.uniform2(keys, dim + DIM_BSDF))
        beta = beta * weight
        alive = np.max(beta, axis=1) > 0.0
        if depth + 1 >= settings.rr_depth:
            q = np.minimum(np.max(beta, axis=1), 1.0)          # survival probability
            alive &= rng.uniform(keys, dim + DIM_RR) < q
            beta = beta / np.where(alive, q, 1.0)[:, None]
        path, beta, keys, wi = path[alive], beta[alive], keys[alive], wi[alive]
        o = geometry.offset_origin(si.p[alive], si.p_error[alive], si.ng[alive], wi)
        d = wi.astype(np.float32)
        t_max = None
        if len(path) == 0:
            break
    return L
