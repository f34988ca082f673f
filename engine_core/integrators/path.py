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
    Le         emission eps (radiance, W sr⁻¹ m⁻²) of a surface, a Blender light, or the world where a ray escapes
    visibility an Embree query: g(x, x') is the first surface along the ray, V(x, y) a shadow ray

Bounces follow Cycles: ``max_bounces = N`` keeps paths of up to N + 1 reflections, so emission is gathered at
vertices 0 .. N + 1 (terms 0 .. N + 1) and next-event estimation runs at vertices 0 .. N. Russian roulette after
``rr_depth`` reflections survives with q = min(1, sqrt(max_rgb(beta))) and divides beta by q: unbiased.

Estimators (``estimator``), each a truncation of the same series, so each one's bias is measurable:
    PATH     Kajiya's full path tracing: every term up to max_bounces + 1.
    DIRECT   terms i <= 1: emission seen directly plus light reflected once (max_bounces = 0).
    WHITTED  chains of delta (mirror, smooth glass) reflections from the camera, ended at the first non-delta
             vertex by its direct light: the seed's I = g eps + g sum_i [M0 g]^i eps0, eps0 = direct light.
"""
from dataclasses import dataclass

import numpy as np

from .. import geometry
from ..bsdfs import principled
from ..records import Record
from ..sampling.sampler import Sampler
from ..vec import dot, finite_rows, max_rgb, take
from . import ray_state, shading, shadows
from .passes import Accumulator, PassRequest

ESTIMATORS = ("PATH", "DIRECT", "WHITTED")

# Sample dimensions: 0, 1 are the film jitter; vertex k uses DIM_BOUNCE + DIMS_PER_BOUNCE * k + offset.
DIM_BOUNCE = 2
DIMS_PER_BOUNCE = 7
DIM_BSDF, DIM_RR, DIM_LIGHT_SELECT, DIM_LIGHT_POINT, DIM_LOBE = 0, 2, 3, 4, 6
STRATIFIED_VERTICES = 3      # vertices whose decisions draw Owen-scrambled Sobol points (deeper: hashed)
STRATIFIED_DIMS = DIM_BOUNCE + DIMS_PER_BOUNCE * STRATIFIED_VERTICES
DIM_SPLIT_BASE = 1 << 20     # extra light samples (light_samples > 1) draw from dimensions past every path's own
_FAR = np.float32(3.0e38)


def check_estimator(estimator):
    if estimator not in ESTIMATORS:
        raise ValueError(f"unknown estimator {estimator!r}: expected one of {ESTIMATORS}")


def power_heuristic(pdf_a, pdf_b):
    """MIS weight of strategy a against b (Veach's power heuristic, beta = 2); 0 where both pdfs are 0."""
    a2, b2 = pdf_a * pdf_a, pdf_b * pdf_b
    total = a2 + b2
    return np.where(total > 0.0, a2 / np.where(total > 0.0, total, 1.0), 0.0)


def russian_roulette(beta, u, eta_scale=None):
    """Continue a path with probability q = min(1, sqrt(max_rgb(beta x eta_scale))), divide its throughput by q:
    E[beta'] = beta (unbiased for any q > 0).

    The square root (Cycles' choice) keeps dim paths alive a little longer than q = max_rgb(beta): less variance
    per path for slightly longer paths. ``eta_scale`` (N,) undoes refraction's radiance scaling (beta / eta^2
    inside glass), which says nothing about the path's worth. Returns (survive (N,) bool, beta' (N, 3)).
    """
    worth = max_rgb(beta) if eta_scale is None else max_rgb(beta) * eta_scale
    q = np.minimum(np.sqrt(np.maximum(worth, 0.0)), 1.0)
    survive = u < q
    return survive, beta / np.where(survive, q, 1.0)[:, None]


@dataclass
class PathState(Record):
    """The live paths of a wave and the rays they trace next, as arrays compacted together (SoA)."""
    row: np.ndarray         # (N,) row of L each live path adds to
    o: np.ndarray           # (N, 3) float32 ray origins, accelerator frame
    d: np.ndarray           # (N, 3) float32 unit ray directions
    t_max: np.ndarray       # (N,) float32 far clip of camera rays, or None (rays that run to infinity)
    keys: object            # SampleKeys
    beta: np.ndarray        # (N, 3) throughput prod f |cos| / pdf
    pdf_prev: np.ndarray    # (N,) solid-angle pdf of the BSDF sample that made the current ray
    delta_prev: np.ndarray  # (N,) bool: that sample was a delta lobe (camera rays count as delta)
    final: np.ndarray       # (N,) bool: WHITTED: the ray left a rough vertex; gather emission, stop
    mis_t: np.ndarray       # (N,) distance from the last vertex that was not a transparent crossing to this ray's
                            #   origin (MIS measures from that vertex)
    eta_scale: np.ndarray   # (N,) product of etap^2 over refractions (for Russian roulette)
    width: np.ndarray = None   # (N,) ray cone (Cycles' compact differentials): footprint width + spread t at distance
    spread: np.ndarray = None  # t, m; each vertex starts the next ray at its own footprint, the spread stays the
                               #   camera's (Cycles keeps ray.dD). None: no program reads footprints
    ray: dict = None           # the rays' kind and depths (ray_state.py; the Light Path node), or None

    @staticmethod
    def camera(o, d, t_max, keys, cones=None, light_path=False):
        """The paths of N camera rays: throughput 1, MIS state of a delta vertex (the camera)."""
        n = len(o)
        width, spread = (None, None) if cones is None else cones
        return PathState(row=np.arange(n), o=o, d=d, t_max=t_max, keys=keys, beta=np.ones((n, 3)),
                         pdf_prev=np.zeros(n), delta_prev=np.ones(n, bool), final=np.zeros(n, bool),
                         mis_t=np.zeros(n), eta_scale=np.ones(n), width=width, spread=spread,
                         ray=ray_state.camera(n) if light_path else None)

    def __len__(self):
        return len(self.row)


@dataclass
class BSDFSample(Record):
    """One direction sampled from each vertex's BSDF (principled.sample)."""
    wi: np.ndarray        # (N, 3) world direction
    weight: np.ndarray    # (N, 3) f |cos theta_i| / pdf
    pdf: np.ndarray       # (N,) solid-angle pdf (delta lobes: see principled.sample)
    is_delta: np.ndarray  # (N,) bool
    lobe: np.ndarray      # (N,) the lobe chosen (principled.LOBES index, -1: none)


class _MIS:
    """How the two strategies share each term: Veach's power heuristic (default), or one strategy alone (for the
    strategy-agreement tests: 'BSDF' = no light sampling, 'LIGHT' = BSDF-found emission only where light
    sampling cannot reach it: camera rays, after delta lobes, lights without a density)."""

    def __init__(self, n_light, strategy="MIS"):
        self.n_light, self.strategy = n_light, strategy

    def __bool__(self):
        return self.n_light > 0

    def bsdf_weight(self, pdf_prev, delta_prev, pdf_light):
        """Weight of emission the BSDF strategy found, from rays sampled with pdf_prev (delta_prev: a delta lobe,
        which light sampling cannot follow: weight 1) against the light strategy's pdf_light."""
        if self.strategy == "LIGHT":
            return np.where(delta_prev | ~(pdf_light > 0.0), 1.0, 0.0)
        return np.where(delta_prev, 1.0, power_heuristic(pdf_prev, self.n_light * pdf_light))

    def light_weight(self, pdf_light, pdf_bsdf, is_delta):
        """Weight of one of ``n_light`` light samples; delta lights have weight 1."""
        if self.strategy == "LIGHT":
            return np.ones(len(pdf_light))
        return np.where(is_delta, 1.0, power_heuristic(self.n_light * pdf_light, pdf_bsdf))


class _Wave:
    """What one wave's stages share: the scene, the settings' consequences (render.RenderSettings: max_bounces,
    rr_depth, use_nee, estimator, light_samples, the clamps, debug.prune and debug.strategy), the sampler and the
    accumulator."""

    def __init__(self, scene, settings, acc, sampler):
        check_estimator(settings.estimator)
        self.scene, self.settings, self.acc = scene, settings, acc
        self.sampler = sampler or Sampler(stratified_dims=STRATIFIED_DIMS)
        self.max_bounces = 0 if settings.estimator == "DIRECT" else settings.max_bounces
        self.whitted = settings.estimator == "WHITTED"
        lights = scene.lights
        n_light = max(1, settings.light_samples) if settings.use_nee else 0        # MIS counts the light samples
        self.mis = _MIS(n_light, settings.debug.strategy)
        self.use_nee = settings.use_nee and not (settings.debug.prune and lights.empty)
        self.light_hits = lights.hittable
        self.emissive = (max_rgb(scene.emission) > 0.0) | scene.materials.textured_emission   # (M,) that emit
        self.clamp = (0.0, float(settings.clamp_direct), float(settings.clamp_indirect))    # per term 0, 1, >= 2

    def add(self, rows, value, term):
        """L[rows] += value for Neumann term ``term`` (the reflections it took), clamped as Cycles clamps: a
        contribution of term 1 (direct light) or >= 2 (indirect) whose brightest channel exceeds that term's limit
        is scaled down to it, hue kept (biased, less variance; off when the limit is 0, the default). Emission
        seen directly (term 0) is never clamped."""
        limit = self.clamp[min(term, 2)]
        if limit > 0.0:
            peak = np.max(value, axis=1, keepdims=True)
            value = value * np.minimum(1.0, limit / np.maximum(peak, 1e-300))
        self.acc.add(rows, value, term)


def radiance(scene, o, d, t_max, keys, settings, request=None, cones=None, sampler=None):
    """Estimate the radiance arriving along each camera ray: L (N, 3) float64, W sr⁻¹ m⁻².

    o, d: (N, 3) float32 rays in the accelerator frame; t_max: (N,) float32 far clip; keys: SampleKeys per ray;
    settings: render.RenderSettings; cones: the rays' (width, spread) (camera.ray_cones) where a shader program
    reads footprints, or None; sampler: the keys' Sampler (None: stratified Sobol).
    With a PassRequest, returns the passes.Accumulator instead (L, series terms and first-hit data).

    Each vertex `depth` of the Neumann series runs the same stages (pbrt's wavefront Render loop):
        rays       drop non-finite rays, trace the rest (g: the first surface along each)
        escaped    rays that left the scene see the world and suns; all see the Blender lights they crossed
        surface    the hit's SurfaceInteraction and its shader programs' values
        emission   a = Le at the hit, MIS-weighted against light sampling (the BSDF strategy's estimate)
        direct     next-event estimation: a light point, a shadow ray, f |cos| Li V / p (the light strategy)
        scatter    sample omega_{i+1} from the BSDF: beta *= f |cos| / p, Russian roulette, spawn the next rays
    """
    acc = Accumulator(len(o), request or PassRequest())
    wave = _Wave(scene, settings, acc, sampler)
    path = PathState.camera(o, d, t_max, keys, cones, scene.uses_light_path)
    for depth in range(wave.max_bounces + 2):
        path = _drop_nonfinite_rays(acc, path)
        if len(path) == 0:
            break
        hits = scene.accel.intersect(path.o, path.d, path.t_max)
        _gather_escaped(wave, path, hits, depth)
        path, hits = path.take(hits.hit), hits.take(hits.hit)
        if len(path) == 0:
            break
        si = _surface(scene, path, hits)
        _gather_emission(wave, path, si, hits, depth)
        if depth == wave.max_bounces + 1:
            break
        if wave.whitted and path.final.any():     # WHITTED: a ray that left a rough vertex gathers emission only
            keep = ~path.final
            path, si, hits = path.take(keep), si.take(keep), hits.take(keep)
            if len(path) == 0:
                break
        dim = DIM_BOUNCE + DIMS_PER_BOUNCE * depth
        bsdf = shading.prepare_bsdf(scene, si)        # on the normal each lobe needs (shading.py)
        if depth == 0 and acc.aov:
            _record_first_hit(scene, acc, path.row, si, hits, bsdf, _emission(scene, si))
        if wave.use_nee:
            wave.add(path.row, path.beta * direct_light(scene, si, bsdf, wave.sampler, path.keys, dim, wave.mis),
                     depth + 1)
        path = _scatter(wave, path, si, hits, bsdf, depth, dim)
        if len(path) == 0:
            break
    return acc if request is not None else acc.L


def _drop_nonfinite_rays(acc, path):
    """The NaN firewall on rays: a non-finite ray poisons its camera sample (dropped by the film) and ends."""
    ok = finite_rows(path.o, path.d)
    if ok is None:
        return path
    acc.L[path.row[~ok]] = np.nan
    return path.take(ok)


def _surface(scene, path, hits):
    """The hits' SurfaceInteraction with what their shader programs read (footprints, ray state) and set."""
    si = geometry.surface_interaction(scene.accel, hits, path.d, scene.material_idx, scene.corner_normals)
    if path.width is not None:
        si.footprint = path.width + path.spread * hits.t.astype(np.float64)
    if path.ray is not None:
        si.ray_state = ray_state.at_hits(path.ray, path.mis_t + hits.t)
    si.values = shading.shader_values(scene, si)  # textured materials: their programs, once per vertex
    return si


def _scatter(wave, path, si, hits, bsdf, depth, dim):
    """Sample omega_{i+1} from the BSDF, beta *= m_i / p = f |cos| / pdf, roulette; the surviving paths with their
    next rays (spawned off the surface)."""
    sampler, settings = wave.sampler, wave.settings
    u_lobe = None if bsdf.active == (principled.DIFFUSE,) else sampler.get1d(path.keys, dim + DIM_LOBE)
    wi, weight, pdf, is_delta = principled.sample(bsdf, u_lobe, sampler.get2d(path.keys, dim + DIM_BSDF))
    s = BSDFSample(wi=wi, weight=weight, pdf=pdf, is_delta=is_delta, lobe=bsdf.sampled_lobe)
    path.beta = path.beta * s.weight
    finite = finite_rows(path.beta)
    if finite is not None:      # a non-finite BSDF sample poisons its camera sample: the NaN firewall drops it
        poisoned = ~finite
        wave.acc.L[path.row[poisoned]] = np.nan
        path.beta[poisoned] = 0.0
    path.eta_scale = path.eta_scale * principled.eta_scale(bsdf, s.wi)
    # A transparent crossing is not a scattering for MIS: the light strategy's shadow rays see through it
    # (shadows.py), so the path keeps the pdf of its last real vertex and the distance travelled since.
    pdf, is_delta = s.pdf, s.is_delta
    crossed = s.lobe == principled.TRANSPARENT
    if crossed.any():
        path.mis_t = np.where(crossed, path.mis_t + hits.t, 0.0)
        pdf, is_delta = np.where(crossed, path.pdf_prev, pdf), np.where(crossed, path.delta_prev, is_delta)
    elif path.mis_t.any():
        path.mis_t = np.zeros(len(path))
    path.pdf_prev, path.delta_prev, path.final = pdf, is_delta, path.final | ~is_delta
    # A direction on different sides of the shading and the geometric surface would leak light: it ends.
    alive = (max_rgb(path.beta) > 0.0) & consistent_side(s.wi, si.ng, bsdf.side_normal)
    if depth + 1 >= settings.rr_depth:
        survive, path.beta = russian_roulette(path.beta, sampler.get1d(path.keys, dim + DIM_RR), path.eta_scale)
        alive &= survive
    if path.width is not None:
        path.width = si.footprint
    if path.ray is not None:
        path.ray = ray_state.scattered(path.ray, s.lobe, s.is_delta, s.wi, si.ng)
    path.o = path.d = None                   # the rays just traced: replaced below, not worth compacting
    path = path.take(alive)
    wi = take(s.wi, alive)
    path.o = geometry.spawn_origin(take(si.p, alive), take(si.offset, alive), take(si.ng, alive), wi)
    path.d = wi.astype(np.float32)
    path.t_max = None
    return path


def _gather_emission(wave, path, si, hits, depth):
    """Surface emission Le the BSDF strategy found at vertex ``depth`` (at the vertices on emissive materials),
    weighted by beta and by MIS against the light strategy."""
    rows = np.flatnonzero(wave.emissive[si.material])
    if len(rows) == 0:
        return
    scene, mis = wave.scene, wave.mis
    Le = _emission(scene, si, rows)
    table = scene.lights
    if mis and table.has_emitters:
        dist = hits.t[rows].astype(np.float64) + path.mis_t[rows]
        pdf_light = table.emitter_pdf(hits.prim[rows], dist * dist, take(si.ng, rows), take(si.wo, rows),
                                      hits.u[rows], hits.v[rows])
        Le = Le * mis.bsdf_weight(path.pdf_prev[rows], path.delta_prev[rows], pdf_light)[:, None]
    wave.add(path.row[rows], take(path.beta, rows) * Le, depth)


def _emission(scene, si, rows=None):
    """Le (N, 3) of the surface at the vertices ``rows`` (None: all): the material's, or its program's per hit."""
    if si.values is not None and "emission" in si.values:
        return si.values["emission"] if rows is None else take(si.values["emission"], rows)
    return take(scene.emission, si.material if rows is None else si.material[rows])


def _record_first_hit(scene, acc, rows, si, hits, bsdf, Le):
    """The camera ray's own surface: data passes, emission seen directly, lobe colors (passes.py)."""
    request = acc.request
    position = si.p
    acc.set("Position", rows, position + scene.accel.origin)
    acc.set("Depth", rows, dot(position - request.eye, np.broadcast_to(request.forward, position.shape)))
    acc.set("Normal", rows, bsdf.n)
    acc.set("Denoising Normal", rows, bsdf.n)
    if "Emission" in acc.aov:                 # added: a Blender light the camera ray crossed first is in it too
        acc.aov["Emission"][rows] += Le
    if acc.wants("Object Index") and scene.object_index is not None:
        acc.set("Object Index", rows, scene.object_index[si.prim])
    if acc.wants("Material Index"):
        acc.set("Material Index", rows, scene.materials.pass_index[si.material])
    if acc.wants("UV"):                                         # (0, 0) on meshes without a UV map
        st = np.zeros((len(rows), 2))
        if scene.uvs is not None:
            uv = take(scene.uvs, si.prim)                       # (n, 3, 2) per scene triangle
            b1, b2 = hits.u.astype(np.float64)[:, None], hits.v.astype(np.float64)[:, None]
            st = (1.0 - b1 - b2) * uv[:, 0] + b1 * uv[:, 1] + b2 * uv[:, 2]
        acc.set("UV", rows, np.concatenate([st, np.ones((len(rows), 1))], axis=1))
    if acc.wants("Diffuse Color", "Glossy Color", "Transmission Color", "Denoising Albedo"):
        diffuse, glossy, transmission = principled.lobe_colors(bsdf)
        acc.set("Diffuse Color", rows, diffuse)
        acc.set("Glossy Color", rows, glossy)
        acc.set("Transmission Color", rows, transmission)
        acc.set("Denoising Albedo", rows, np.clip(diffuse + glossy + transmission, 0.0, 1.0))


def _gather_escaped(wave, path, hits, depth):
    """The BSDF strategy's light that is not on a surface: Blender lights the rays cross before their hit (they
    are transparent, as in Cycles: the path goes on through them), and, for rays that left the scene, the world
    and suns with an angle; each MIS-weighted against light sampling."""
    table, acc, mis = wave.scene.lights, wave.acc, wave.mis
    if wave.light_hits:
        _gather_light_hits(wave, path, np.where(hits.hit, hits.t, np.inf), depth)
    escaped = ~hits.hit
    if not escaped.any():
        return
    rows = np.flatnonzero(escaped)
    d_esc = path.d[rows].astype(np.float64)
    beta, pdf_prev, delta_prev = path.beta[rows], path.pdf_prev[rows], path.delta_prev[rows]
    seen = table.escaped(d_esc)
    if seen.world is not None:
        Le = seen.world
        if mis:
            Le = Le * mis.bsdf_weight(pdf_prev, delta_prev, seen.world_pdf())[:, None]
        if depth == 0:
            acc.set("Environment", path.row[rows], Le)
        if not (depth == 0 and acc.request.transparent):
            wave.add(path.row[rows], beta * Le, depth)
    if depth == 0 and acc.request.transparent:
        acc.alpha[path.row[rows]] = 0.0
    for index, Le in seen.suns:
        if mis:
            Le = Le * mis.bsdf_weight(pdf_prev, delta_prev, seen.sun_pdf(index))[:, None]
        wave.add(path.row[rows], beta * Le, depth)


def _gather_light_hits(wave, path, t_surface, depth):
    """Blender lights the rays cross before ``t_surface`` add their emission; camera rays see lights visible to
    the camera, others the MIS-enabled ones."""
    table, acc, mis = wave.scene.lights, wave.acc, wave.mis
    o64, d64 = path.o.astype(np.float64), path.d.astype(np.float64)
    crossed = table.crossed(o64, d64, t_surface, camera=depth == 0)
    rows = crossed.rows
    if len(rows) == 0:
        return
    Le = crossed.Le
    if mis and depth > 0:
        origin = o64[rows] - path.mis_t[rows, None] * d64[rows]       # the last vertex that scattered
        pdf_light = table.crossed_pdf(crossed.light, origin, d64[rows])
        Le = Le * mis.bsdf_weight(path.pdf_prev[rows], path.delta_prev[rows], pdf_light)[:, None]
    wave.add(path.row[rows], path.beta[rows] * Le, depth)
    if depth == 0 and "Emission" in acc.aov:
        acc.aov["Emission"][path.row[rows]] += Le


def consistent_side(wi, ng, ns):
    """(N,) True where wi is strictly on the same side of the geometric normal ng and of the shading normal ns."""
    if ns is ng:                                  # flat shading: one dot product decides
        cos = dot(wi, ng)
        return cos * cos > 0.0
    return dot(wi, ng) * dot(wi, ns) > 0.0


def direct_light(scene, si, bsdf, sampler, keys, dim, mis):
    """Next-event estimate at each vertex: (1/M) sum_j f |cos theta_x| Li V / p(w_j), MIS-weighted; (N, 3).

    M = ``n_samples`` light samples per vertex (the seed's splitting of p(omega)), each drawn by
    the light table (lights/selection.py; its pdf includes the choice of light) and tested by a shadow ray offset at the surface
    (and at an emissive triangle). The MIS weights count the M light samples against the one BSDF sample:
    w_light = (M p_l)^2 / ((M p_l)^2 + p_b^2); delta lights have weight 1.
    """
    n = len(si.p)
    rough = bsdf.has_rough                  # a vertex with only delta lobes (or none) cannot use a light sample
    n_rough = int(np.count_nonzero(rough))
    if scene.lights.empty or n_rough == 0:
        return np.zeros((n, 3))
    if n_rough >= 0.75 * n:                 # mostly rough: mask the others out rather than gather every record
        rows, si_r, bsdf_r, keys_r, mask = slice(None), si, bsdf, keys, (None if n_rough == n else rough)
    else:
        rows = np.flatnonzero(rough)
        si_r, bsdf_r, keys_r, mask = si.take(rows), bsdf.take(rows), keys.take(rows), None
    acc = 0.0
    n_samples = mis.n_light
    for j in range(n_samples):
        base = dim if j == 0 else DIM_SPLIT_BASE + DIMS_PER_BOUNCE * (dim * 64 + j)
        u_select = sampler.get1d(keys_r, base + DIM_LIGHT_SELECT)
        u_point = sampler.get2d(keys_r, base + DIM_LIGHT_POINT)
        acc = acc + _one_light_sample(scene, si_r, bsdf_r, u_select, u_point, mis, mask)
    contrib = np.zeros((n, 3))
    contrib[rows] = acc / n_samples
    return contrib


def _one_light_sample(scene, si, bsdf, u_select, u_point, mis, mask=None):
    """One light sample per row (rows outside ``mask`` contribute 0): f |cos| Li V w / pdf, (N, 3)."""
    ls = scene.lights.sample(scene.accel, si.p, u_select, u_point)
    cos_x = np.abs(dot(bsdf.n, ls.wi))
    # the light must be on one side of both the shading and the geometric surface (no light through it)
    ok = consistent_side(ls.wi, si.ng, bsdf.side_normal) & (ls.pdf > 0.0) & (max_rgb(ls.Li) > 0.0)
    if mask is not None:
        ok &= mask
    contrib = np.zeros((len(ls.wi), 3))
    idx = np.flatnonzero(ok)
    if len(idx) == 0:
        return contrib
    visible = _visibility(scene, si, ls.take(idx), idx)     # V(x, y): 0 blocked, a transparent layer's tint
    lit = max_rgb(visible) > 0.0
    idx, visible = idx[lit], visible[lit]
    if len(idx) >= 0.75 * len(ls.wi):   # most rows lit: evaluate every row rather than gather the BSDF record
        f, pdf_bsdf = principled.evaluate(bsdf, ls.wi)
        f, pdf_bsdf = take(f, idx), pdf_bsdf[idx]
    else:
        f, pdf_bsdf = principled.evaluate(bsdf.take(idx), take(ls.wi, idx))
    w = mis.light_weight(ls.pdf[idx], pdf_bsdf, ls.is_delta[idx])
    contrib[idx] = f * (cos_x[idx] * w / ls.pdf[idx])[:, None] * take(ls.Li, idx) * visible
    return contrib


def _visibility(scene, si, ls, idx):
    """V (n, 3) of the light samples ``ls`` (the rows ``idx`` of si): shadow rays from the surface (offset off
    it) to the light point (offset off an emissive triangle; dist less a hair toward other lights, inf toward the
    world and suns), through transparent layers (shadows.py); lights that cast no shadow are not tested."""
    o = geometry.spawn_origin(take(si.p, idx), take(si.offset, idx), take(si.ng, idx), ls.wi)
    mesh = np.isfinite(ls.target[:, 0])
    seg = ls.wi.copy()
    seg[mesh] = ls.target[mesh] - o[mesh]
    seg_len = np.sqrt(dot(seg, seg))
    d = (seg / np.where(seg_len > 0.0, seg_len, 1.0)[:, None]).astype(np.float32)
    t_max = np.minimum(np.where(mesh, seg_len, ls.dist * (1.0 - 1e-6)), _FAR).astype(np.float32)
    casts = scene.lights.casts_shadow(ls.source)
    visible = np.ones((len(idx), 3))
    if casts.any():
        test = slice(None) if casts.all() else np.flatnonzero(casts)
        state = None if si.ray_state is None else ray_state.shadow({k: take(v, take(idx, test))
                                                                    for k, v in si.ray_state.items()})
        visible[test] = shadows.transmittance(scene, take(o, test), take(d, test), t_max[test], state)
    return visible
