"""Kajiya's path estimator, one wave of paths at a time.

The seed writes the rendering equation in operator form, I = g eps + g M I, and solves it by the Neumann series
I = g sum_i (M g)^i eps: term i is light that reflected i times. A path of length l is a Monte Carlo sample of term l,

    x_l = (prod_{i=0}^{l} m_i) a / p(omega),    p(omega) = p(omega_0) prod_i p(omega_i, omega_{i+1}),

and one path contributes to every term at once: at each vertex the emission a = Le seen there is weighted by the
running product ``beta`` = prod f |cos| / p of the reflections so far. Each term is estimated by two strategies,
p(omega_i, omega_{i+1}) from the BSDF (the ray hits an emitter) and from the emitters (next-event estimation: a
point y on an emitter and a shadow ray), combined by multiple importance sampling with the power heuristic.

    beta       running product of f |cos theta_i| / pdf (Russian roulette folded in)
    depth      number of reflections so far = the Neumann term index of emission picked up at this vertex
    Le         emission eps (radiance, W sr⁻¹ m⁻²) of the surface, or of the world where the ray escapes
    visibility an Embree query: g(x, x') is the first surface along the ray, V(x, y) a shadow ray

Bounces follow Cycles: ``max_bounces = N`` keeps paths of up to N + 1 reflections, so emission is gathered at
vertices 0 .. N + 1 (terms 0 .. N + 1) and next-event estimation runs at vertices 0 .. N. Russian roulette after
``rr_depth`` reflections survives with q = min(1, max_rgb(beta)) and divides beta by q: unbiased.

Estimators (``estimator``), each a truncation of the same series, so each one's bias is measurable:
    PATH     Kajiya's full path tracing: every term up to max_bounces + 1.
    DIRECT   terms i <= 1: emission seen directly plus light reflected once (max_bounces = 0).
    WHITTED  chains of delta (mirror, smooth glass) reflections from the camera, ended at the first non-delta
             vertex by its direct light: the seed's I = g eps + g sum_i [M0 g]^i eps0, eps0 = direct light.
"""
from dataclasses import dataclass

import numpy as np

from .. import geometry
from ..bsdfs import diffuse
from ..lights import mesh_emitters
from ..sampling.sampler import Sampler
from ..vec import dot, max_rgb

ESTIMATORS = ("PATH", "DIRECT", "WHITTED")

# Sample dimensions: 0, 1 are the film jitter; vertex k uses DIM_BOUNCE + DIMS_PER_BOUNCE * k + offset.
DIM_BOUNCE = 2
DIMS_PER_BOUNCE = 6
DIM_BSDF, DIM_RR, DIM_LIGHT_SELECT, DIM_LIGHT_POINT = 0, 2, 3, 4
DIM_SPLIT_BASE = 1 << 20     # extra light samples (light_samples > 1) draw from dimensions past every path's own


@dataclass
class PathSettings:
    max_bounces: int = 12     # Cycles' meaning: up to max_bounces + 1 reflections
    rr_depth: int = 3         # reflections before Russian roulette may end a path
    use_nee: bool = True      # next-event estimation + MIS; False = BSDF sampling only
    estimator: str = "PATH"   # PATH, DIRECT or WHITTED (see the module docstring)
    light_samples: int = 1    # shadow rays per vertex (next-event estimation splitting)
    prune: bool = True        # skip stages the scene cannot use (NEE without emitters, ...)
    sampler: Sampler = None   # None: stratified Sobol (Sampler())


@dataclass
class SceneData:
    """What the estimator reads: the accelerator plus per-triangle and per-material arrays."""
    accel: object                # accel.Accel
    emitters: object             # mesh_emitters.EmitterTable
    material_idx: np.ndarray     # (T,) int64 material row per scene triangle
    albedo: np.ndarray           # (M, 3) float64
    emission: np.ndarray         # (M, 3) float64
    world_radiance: np.ndarray   # (3,) float64
    corner_normals: np.ndarray = None  # (T', 3, 3) per accelerator primitive, or None (flat shading)


def power_heuristic(pdf_a, pdf_b):
    """MIS weight of strategy a against b (Veach's power heuristic, beta = 2); 0 where both pdfs are 0."""
    a2, b2 = pdf_a * pdf_a, pdf_b * pdf_b
    total = a2 + b2
    return np.where(total > 0.0, a2 / np.where(total > 0.0, total, 1.0), 0.0)


def russian_roulette(beta, u):
    """Continue a path with probability q = min(1, max_rgb(beta)) and divide its throughput by q: E[beta'] = beta.

    Returns (survive (N,) bool, beta' (N, 3)); u: (N,) uniform.
    """
    q = np.minimum(max_rgb(beta), 1.0)
    survive = u < q
    return survive, beta / np.where(survive, q, 1.0)[:, None]


def radiance(scene, o, d, t_max, keys, settings):
    """Estimate the radiance arriving along each camera ray: L (N, 3) float64, W sr⁻¹ m⁻².

    o, d: (N, 3) float32 rays in the accelerator frame; t_max: (N,) float32 far clip; keys: SampleKeys per ray.
    """
    if settings.estimator not in ESTIMATORS:
        raise ValueError(f"unknown estimator {settings.estimator!r}: expected one of {ESTIMATORS}")
    sampler = settings.sampler or Sampler()
    max_bounces = 0 if settings.estimator == "DIRECT" else settings.max_bounces
    whitted = settings.estimator == "WHITTED"
    L = np.zeros((len(o), 3))
    beta = np.ones((len(o), 3))
    path = np.arange(len(o))                       # row of L each live ray adds to
    pdf_prev = np.zeros(len(o))                    # solid-angle pdf of the BSDF sample that made the ray
    final = np.zeros(len(o), bool)                 # WHITTED: the ray left a rough vertex; gather emission, stop
    use_nee = settings.use_nee and not (settings.prune and scene.emitters.empty)
    for depth in range(max_bounces + 2):
        hits = scene.accel.intersect(o, d, t_max)
        hit = hits.hit
        # Escaped rays see the world (no world light sampling yet: the BSDF strategy has weight 1).
        L[path[~hit]] += beta[~hit] * scene.world_radiance
        path, beta, d, keys, pdf_prev, final = (path[hit], beta[hit], d[hit], keys.take(hit), pdf_prev[hit],
                                                final[hit])
        hits = hits.take(hit)
        if len(path) == 0:
            break
        si = geometry.surface_interaction(scene.accel, hits, d, scene.material_idx, scene.corner_normals)
        # Emission found by the BSDF strategy: a = Le at vertex `depth`, MIS-weighted against NEE.
        Le = scene.emission[si.material]
        if use_nee and depth > 0 and not scene.emitters.empty:
            pdf_light = mesh_emitters.solid_angle_pdf(scene.emitters.pdf_area[hits.prim],
                                                      hits.t.astype(np.float64) ** 2, si.ng, si.wo)
            Le = Le * power_heuristic(pdf_prev, settings.light_samples * pdf_light)[:, None]
        L[path] += beta * Le
        if depth == max_bounces + 1:
            break
        if whitted and final.any():
            keep = ~final
            path, beta, keys, pdf_prev, final = path[keep], beta[keep], keys.take(keep), pdf_prev[keep], final[keep]
            si = si.take(keep)
            if len(path) == 0:
                break
        dim = DIM_BOUNCE + DIMS_PER_BOUNCE * depth
        albedo = scene.albedo[si.material]
        if use_nee:
            L[path] += beta * direct_light(scene, si, albedo, sampler, keys, dim, settings.light_samples)
        # Reflect: sample omega_{i+1} from the BSDF; m_i / p = f |cos| / pdf = rho for a Lambertian vertex.
        wi, weight, pdf_prev = diffuse.sample(albedo, si.ns, sampler.get2d(keys, dim + DIM_BSDF))
        is_delta = np.zeros(len(path), bool)                   # no delta lobes yet: every vertex is rough
        final = final | ~is_delta
        beta = beta * weight
        # A direction below the geometric surface would leak light through it: the path ends there.
        alive = (max_rgb(beta) > 0.0) & (dot(wi, si.ng) > 0.0)
        if depth + 1 >= settings.rr_depth:
            survive, beta = russian_roulette(beta, sampler.get1d(keys, dim + DIM_RR))
            alive &= survive
        path, beta, keys, wi, pdf_prev, final = (path[alive], beta[alive], keys.take(alive), wi[alive],
                                                 pdf_prev[alive], final[alive])
        o = geometry.offset_origin(si.p[alive], si.p_error[alive], si.ng[alive], wi)
        d = wi.astype(np.float32)
        t_max = None
        if len(path) == 0:
            break
    return L


def direct_light(scene, si, albedo, sampler, keys, dim, n_samples=1):
    """Next-event estimate at each vertex: (1/M) sum_j f |cos theta_x| Le V / p(w_j), MIS-weighted; (N, 3).

    M = ``n_samples`` emitter points per vertex (the seed's splitting of p(omega)), each drawn by
    mesh_emitters.sample and tested by a shadow ray offset at both ends. The MIS weights count the M light
    samples against the one BSDF sample: w_light = (M p_l)^2 / ((M p_l)^2 + p_b^2).
    """
    contrib = np.zeros((len(si.p), 3))
    if scene.emitters.empty:
        return contrib
    for j in range(n_samples):
        base = dim if j == 0 else DIM_SPLIT_BASE + DIMS_PER_BOUNCE * (dim * 64 + j)
        u_select = sampler.get1d(keys, base + DIM_LIGHT_SELECT)
        u_point = sampler.get2d(keys, base + DIM_LIGHT_POINT)
        contrib += _one_light_sample(scene, si, albedo, u_select, u_point, n_samples)
    return contrib / n_samples


def _one_light_sample(scene, si, albedo, u_select, u_point, n_samples):
    prim, y, n_y, pdf_area = mesh_emitters.sample(scene.emitters, scene.accel, u_select, u_point)
    to_light = y - si.p
    dist2 = dot(to_light, to_light)
    wi = to_light / np.sqrt(np.where(dist2 > 0.0, dist2, 1.0))[:, None]
    cos_x = dot(si.ns, wi)
    pdf_light = mesh_emitters.solid_angle_pdf(pdf_area, dist2, n_y, wi)
    # the light must be above both the shading and the geometric surface (no light through the surface)
    ok = (cos_x > 0.0) & (dot(si.ng, wi) > 0.0) & (pdf_light > 0.0)
    contrib = np.zeros((len(y), 3))
    if not ok.any():
        return contrib
    idx = np.flatnonzero(ok)
    wi_ok = wi[idx]
    o = geometry.offset_origin(si.p[idx], si.p_error[idx], si.ng[idx], wi_ok)
    target = geometry.offset_origin(y[idx], np.abs(y[idx]) * geometry.GAMMA7, n_y[idx], -wi_ok)
    seg = target.astype(np.float64) - o
    blocked = scene.accel.occluded(o, seg.astype(np.float32), 1.0)
    idx, wi_ok = idx[~blocked], wi_ok[~blocked]
    f = diffuse.eval_f(albedo[idx], si.ns[idx], si.wo[idx], wi_ok)
    pdf_bsdf = diffuse.pdf(si.ns[idx], si.wo[idx], wi_ok)
    Le = scene.emission[scene.material_idx[scene.accel.tri_idx[prim[idx]]]]
    w = power_heuristic(n_samples * pdf_light[idx], pdf_bsdf)
    contrib[idx] = f * (cos_x[idx] * w / pdf_light[idx])[:, None] * Le
    return contrib
