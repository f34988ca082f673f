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
from functools import cached_property

import numpy as np

from .. import geometry
from ..bsdfs import principled
from ..lights import analytic, selection
from ..lights import world as world_light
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


@dataclass
class PathSettings:
    max_bounces: int = 12     # Cycles' meaning: up to max_bounces + 1 reflections
    rr_depth: int = 3         # reflections before Russian roulette may end a path
    use_nee: bool = True      # next-event estimation + MIS; False = BSDF sampling only
    estimator: str = "PATH"   # PATH, DIRECT or WHITTED (see the module docstring)
    light_samples: int = 1    # shadow rays per vertex (next-event estimation splitting)
    prune: bool = True        # skip stages the scene cannot use (NEE without lights, light hits without lights)
    strategy: str = "MIS"     # MIS (power heuristic); LIGHT: light sampling alone (tests); BSDF is use_nee=False
    sampler: Sampler = None   # None: stratified Sobol (Sampler())


@dataclass
class SceneData:
    """What the estimator reads: the accelerator, the lights, and per-triangle and per-material arrays."""
    accel: object                # accel.Accel
    lights: object               # lights.selection.LightTable (emissive triangles, Blender lights, world)
    material_idx: np.ndarray     # (T,) int64 material row per scene triangle
    materials: object            # scene.Materials (lobe weights and parameters per row)
    active_lobes: tuple          # lobe kinds any used material has (principled.active_lobes): the others are pruned
    corner_normals: np.ndarray = None  # (T', 3, 3) per accelerator primitive, or None (flat shading)
    object_index: np.ndarray = None    # (T,) object pass index per scene triangle, or None
    uvs: np.ndarray = None             # (T, 3, 2) UV per scene triangle corner, or None
    attributes: dict = None            # name -> (T, 3, k) per-corner attributes the shader programs read
    instances: object = None           # scene.Instances the shader programs read (object space, Object Info)
    camera: object = None              # scene.Camera, for Texture Coordinate > Camera and Window

    @property
    def emission(self):
        return self.materials.emission

    @cached_property
    def lambertian(self):
        """(M,) bool: materials whose only lobe is Lambert's (shading.lambertian_materials), computed once."""
        return shading.lambertian_materials(self.materials)

    @property
    def world(self):
        return self.lights.world

    @cached_property
    def uses_footprint(self):
        """Whether a shader program reads the rays' footprints (a Bump node): only then are ray cones traced."""
        return any(p is not None and "bump" in p.ops for p in self.materials.programs or [])

    @cached_property
    def uses_light_path(self):
        """Whether a shader program reads the rays' kind and depth (a Light Path node): only then are they kept."""
        programs = self.materials.programs or []
        return any(p is not None and "input.light_path" in p.all_ops for p in programs)

    @cached_property
    def textured(self):
        """(M,) bool: materials with a shader program (per-hit values), computed once."""
        return self.materials.textured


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


class _Path:
    """The live paths of a wave, as arrays compacted together (SoA)."""
    __slots__ = ("row", "beta", "keys", "pdf_prev", "delta_prev", "final", "eta_scale", "mis_t", "width", "spread",
                 "ray")

    def __init__(self, n, keys, cones=None, light_path=False):
        self.row = np.arange(n)                 # row of L each live path adds to
        self.beta = np.ones((n, 3))             # throughput prod f |cos| / pdf
        self.keys = keys                        # SampleKeys
        self.pdf_prev = np.zeros(n)             # solid-angle pdf of the BSDF sample that made the current ray
        self.delta_prev = np.ones(n, bool)      # that sample was a delta lobe (camera rays count as delta)
        self.final = np.zeros(n, bool)          # WHITTED: the ray left a rough vertex; gather emission, stop
        self.mis_t = np.zeros(n)                # distance from the last vertex that was not a transparent crossing
                                                #   to this ray's origin (MIS measures from that vertex)
        self.eta_scale = np.ones(n)             # product of etap^2 over refractions (for Russian roulette)
        # The ray cone (Cycles' compact differentials): footprint width + spread t at distance t, in meters. Each
        # vertex starts the next ray at its own footprint; the spread stays the camera's (Cycles keeps ray.dD).
        self.width, self.spread = (None, None) if cones is None else cones
        self.ray = ray_state.camera(n) if light_path else None   # the rays' kind and depths (Light Path node)

    def take(self, idx):
        self.row, self.beta, self.keys = take(self.row, idx), take(self.beta, idx), self.keys.take(idx)
        self.pdf_prev, self.delta_prev = take(self.pdf_prev, idx), take(self.delta_prev, idx)
        self.final, self.eta_scale = take(self.final, idx), take(self.eta_scale, idx)
        self.mis_t = take(self.mis_t, idx)
        if self.width is not None:
            self.width, self.spread = take(self.width, idx), take(self.spread, idx)
        if self.ray is not None:
            self.ray = {k: take(v, idx) for k, v in self.ray.items()}

    def __len__(self):
        return len(self.row)


class _MIS:
    """How the two strategies share each term: Veach's power heuristic (default), or one strategy alone (for the
    strategy-agreement tests: 'BSDF' = no light sampling, 'LIGHT' = BSDF-found emission only where light
    sampling cannot reach it: camera rays, after delta lobes, lights without a density)."""

    def __init__(self, n_light, strategy="MIS"):
        self.n_light, self.strategy = n_light, strategy

    def __bool__(self):
        return self.n_light > 0

    def bsdf_weight(self, path, pdf_light):
        """Weight of emission the BSDF strategy found; 1 after a delta lobe (light sampling cannot find it)."""
        if self.strategy == "LIGHT":
            return np.where(path.delta_prev | ~(pdf_light > 0.0), 1.0, 0.0)
        return np.where(path.delta_prev, 1.0, power_heuristic(path.pdf_prev, self.n_light * pdf_light))

    def light_weight(self, pdf_light, pdf_bsdf, is_delta):
        """Weight of one of ``n_light`` light samples; delta lights have weight 1."""
        if self.strategy == "LIGHT":
            return np.ones(len(pdf_light))
        return np.where(is_delta, 1.0, power_heuristic(self.n_light * pdf_light, pdf_bsdf))


def radiance(scene, o, d, t_max, keys, settings, request=None, cones=None):
    """Estimate the radiance arriving along each camera ray: L (N, 3) float64, W sr⁻¹ m⁻².

    o, d: (N, 3) float32 rays in the accelerator frame; t_max: (N,) float32 far clip; keys: SampleKeys per ray;
    cones: the rays' (width, spread) (camera.ray_cones) where a shader program reads footprints, or None.
    With a PassRequest, returns the passes.Accumulator instead (L, series terms and first-hit data).
    """
    acc = Accumulator(len(o), request or PassRequest())
    if settings.estimator not in ESTIMATORS:
        raise ValueError(f"unknown estimator {settings.estimator!r}: expected one of {ESTIMATORS}")
    sampler = settings.sampler or Sampler(stratified_dims=STRATIFIED_DIMS)
    max_bounces = 0 if settings.estimator == "DIRECT" else settings.max_bounces
    whitted = settings.estimator == "WHITTED"
    table = scene.lights
    n_light = settings.light_samples if settings.use_nee else 0   # MIS counts the light samples taken
    mis = _MIS(n_light, settings.strategy)
    use_nee = settings.use_nee and not (settings.prune and table.empty)
    light_hits = len(table.lights) > 0 and analytic.hittable(table.lights).any()
    emissive = (max_rgb(scene.emission) > 0.0) | scene.materials.textured_emission   # (M,) materials that emit
    path = _Path(len(o), keys, cones, scene.uses_light_path)
    for depth in range(max_bounces + 2):
        ok = finite_rows(o, d)
        if ok is not None:      # a non-finite ray poisons its sample (the NaN firewall drops it) and stops here
            acc.L[path.row[~ok]] = np.nan
            path.take(ok)
            o, d = o[ok], d[ok]
            t_max = None if t_max is None else t_max[ok]
            if len(path) == 0:
                break
        hits = scene.accel.intersect(o, d, t_max)
        hit = hits.hit
        if light_hits:
            _gather_light_hits(table, acc, path, o, d, np.where(hit, hits.t, np.inf), depth, mis)
        _gather_escaped(table, acc, path, d, ~hit, mis, depth)
        path.take(hit)
        d, hits = take(d, hit), hits.take(hit)
        if len(path) == 0:
            break
        si = geometry.surface_interaction(scene.accel, hits, d, scene.material_idx, scene.corner_normals)
        if path.width is not None:
            si.footprint = path.width + path.spread * hits.t.astype(np.float64)
        if path.ray is not None:
            si.ray_state = ray_state.at_hits(path.ray, path.mis_t + hits.t)
        si.values = shading.shader_values(scene, si)  # textured materials: their programs, once per vertex
        # Emission found by the BSDF strategy: a = Le at vertex `depth`, MIS-weighted against light sampling.
        _gather_emission(scene, acc, path, si, hits, np.flatnonzero(emissive[si.material]), depth, mis)
        if depth == max_bounces + 1:
            break
        if whitted and path.final.any():
            keep = ~path.final
            path.take(keep)
            si, hits = si.take(keep), hits.take(keep)
            if len(path) == 0:
                break
        dim = DIM_BOUNCE + DIMS_PER_BOUNCE * depth
        bsdf = shading.prepare_bsdf(scene, si)        # on the normal each lobe needs (shading.py)
        if depth == 0 and acc.aov:
            _record_first_hit(scene, acc, path.row, si, hits, bsdf, _emission(scene, si))
        if use_nee:
            acc.add(path.row, path.beta * direct_light(scene, si, bsdf, sampler, path.keys, dim, mis), depth + 1)
        # Scatter: sample omega_{i+1} from the BSDF; beta *= m_i / p = f |cos| / pdf.
        u_lobe = None if bsdf.active == (principled.DIFFUSE,) else sampler.get1d(path.keys, dim + DIM_LOBE)
        wi, weight, pdf, is_delta = principled.sample(bsdf, u_lobe, sampler.get2d(path.keys, dim + DIM_BSDF))
        path.beta = path.beta * weight
        finite = finite_rows(path.beta)
        if finite is not None:  # a non-finite BSDF sample poisons its camera sample: the NaN firewall drops it
            poisoned = ~finite
            acc.L[path.row[poisoned]] = np.nan
            path.beta[poisoned] = 0.0
        path.eta_scale = path.eta_scale * principled.eta_scale(bsdf, wi)
        # A transparent crossing is not a scattering for MIS: the light strategy's shadow rays see through it
        # (shadows.py), so the path keeps the pdf of its last real vertex and the distance travelled since.
        crossed = bsdf.sampled_lobe == principled.TRANSPARENT
        if crossed.any():
            path.mis_t = np.where(crossed, path.mis_t + hits.t, 0.0)
            pdf, is_delta = np.where(crossed, path.pdf_prev, pdf), np.where(crossed, path.delta_prev, is_delta)
        elif path.mis_t.any():
            path.mis_t = np.zeros(len(path))
        path.pdf_prev, path.delta_prev, path.final = pdf, is_delta, path.final | ~is_delta
        # A direction on different sides of the shading and the geometric surface would leak light: it ends.
        alive = (max_rgb(path.beta) > 0.0) & consistent_side(wi, si.ng, bsdf.side_normal)
        if depth + 1 >= settings.rr_depth:
            survive, path.beta = russian_roulette(path.beta, sampler.get1d(path.keys, dim + DIM_RR), path.eta_scale)
            alive &= survive
        if path.width is not None:
            path.width = si.footprint
        if path.ray is not None:
            path.ray = ray_state.scattered(path.ray, bsdf.sampled_lobe, is_delta, wi, si.ng)
        path.take(alive)
        wi = take(wi, alive)
        o = geometry.spawn_origin(take(si.p, alive), take(si.offset, alive), take(si.ng, alive), wi)
        d = wi.astype(np.float32)
        t_max = None
        if len(path) == 0:
            break
    return acc if request is not None else acc.L



def _gather_emission(scene, acc, path, si, hits, rows, depth, mis):
    """Surface emission Le the BSDF strategy found at vertex ``depth`` (rows: the vertices on emissive
    materials), weighted by beta and by MIS against the light strategy."""
    if len(rows) == 0:
        return
    Le = _emission(scene, si, rows)
    table = scene.lights
    if mis and not table.emitters.empty:
        dist = hits.t[rows].astype(np.float64) + path.mis_t[rows]
        pdf_light = selection.pdf_emitter_hit(table, hits.prim[rows], dist * dist,
                                              take(si.ng, rows), take(si.wo, rows), hits.u[rows], hits.v[rows])
        Le = Le * mis.bsdf_weight(_Subset(path, rows), pdf_light)[:, None]
    acc.add(path.row[rows], take(path.beta, rows) * Le, depth)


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
    acc.set("Emission", rows, Le)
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


def _gather_escaped(table, acc, path, d, escaped, mis, depth):
    """Rays that leave the scene see the world (and suns with an angle), MIS-weighted against light sampling."""
    if not escaped.any():
        return
    rows = np.flatnonzero(escaped)
    d_esc = d[rows].astype(np.float64)
    beta, sub = path.beta[rows], _Subset(path, rows)
    if not table.world.black:
        Le = world_light.eval_radiance(table.world, d_esc)
        if mis:
            Le = Le * mis.bsdf_weight(sub, selection.pdf_escape(table, d_esc))[:, None]
        if depth == 0:
            acc.set("Environment", path.row[rows], Le)
        if not (depth == 0 and acc.request.transparent):
            acc.add(path.row[rows], beta * Le, depth)
    if depth == 0 and acc.request.transparent:
        acc.alpha[path.row[rows]] = 0.0
    if len(table.lights):
        sun_idx, Le_sun = analytic.escaped_radiance(table.lights, d_esc)       # (S,), (n, S, 3)
        for j, s in enumerate(sun_idx):
            Le = Le_sun[:, j]
            if mis:
                idx = np.full(len(rows), s)
                Le = Le * mis.bsdf_weight(sub, selection.pdf_light_hit(table, idx, np.zeros((len(rows), 3)),
                                                                       d_esc))[:, None]
            acc.add(path.row[rows], beta * Le, depth)


def _gather_light_hits(table, acc, path, o, d, t_surface, depth, mis):
    """Blender lights a ray crosses before its surface hit add their emission (they are transparent, as in Cycles:
    the path goes on through them); camera rays see lights visible to the camera, others the MIS-enabled ones."""
    mask = table.lights.visible_camera if depth == 0 else table.lights.use_mis
    o64, d64 = o.astype(np.float64), d.astype(np.float64)
    _, idx, Le = analytic.intersect(table.lights, o64, d64, t_surface, mask=mask)
    rows = np.flatnonzero(idx >= 0)
    if len(rows) == 0:
        return
    Le = Le[rows]
    if mis and depth > 0:
        sub = _Subset(path, rows)
        origin = o64[rows] - path.mis_t[rows, None] * d64[rows]       # the last vertex that scattered
        pdf_light = selection.pdf_light_hit(table, idx[rows], origin, d64[rows])
        Le = Le * mis.bsdf_weight(sub, pdf_light)[:, None]
    acc.add(path.row[rows], path.beta[rows] * Le, depth)
    if depth == 0 and "Emission" in acc.aov:
        acc.aov["Emission"][path.row[rows]] += Le


class _Subset:
    """The MIS fields of some rows of a _Path."""
    __slots__ = ("pdf_prev", "delta_prev")

    def __init__(self, path, rows):
        self.pdf_prev, self.delta_prev = path.pdf_prev[rows], path.delta_prev[rows]


def consistent_side(wi, ng, ns):
    """(N,) True where wi is strictly on the same side of the geometric normal ng and of the shading normal ns."""
    if ns is ng:                                  # flat shading: one dot product decides
        cos = dot(wi, ng)
        return cos * cos > 0.0
    return dot(wi, ng) * dot(wi, ns) > 0.0


def direct_light(scene, si, bsdf, sampler, keys, dim, mis):
    """Next-event estimate at each vertex: (1/M) sum_j f |cos theta_x| Li V / p(w_j), MIS-weighted; (N, 3).

    M = ``n_samples`` light samples per vertex (the seed's splitting of p(omega)), each drawn by
    lights.selection.sample (pdf includes the choice of light) and tested by a shadow ray offset at the surface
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
    ls, source, target = selection.sample(scene.lights, scene.accel, si.p, u_select, u_point)
    wi = ls.wi
    cos_x = np.abs(dot(bsdf.n, wi))
    # the light must be on one side of both the shading and the geometric surface (no light through it)
    ok = consistent_side(wi, si.ng, bsdf.side_normal) & (ls.pdf > 0.0) & (max_rgb(ls.Li) > 0.0)
    if mask is not None:
        ok &= mask
    contrib = np.zeros((len(wi), 3))
    idx = np.flatnonzero(ok)
    if len(idx) == 0:
        return contrib
    wi_ok, target_ok = take(wi, idx), take(target, idx)
    o = geometry.spawn_origin(take(si.p, idx), take(si.offset, idx), take(si.ng, idx), wi_ok)
    mesh = np.isfinite(target_ok[:, 0])
    seg = wi_ok.copy()
    seg[mesh] = target_ok[mesh] - o[mesh]
    seg_len = np.sqrt(dot(seg, seg))
    d = (seg / np.where(seg_len > 0.0, seg_len, 1.0)[:, None]).astype(np.float32)
    t_max = np.minimum(np.where(mesh, seg_len, ls.dist[idx] * (1.0 - 1e-6)), _FAR).astype(np.float32)
    source_ok = source[idx]
    shadowed = source_ok >= 0
    casts = np.ones(len(idx), bool)
    if shadowed.any():
        casts[shadowed] = scene.lights.lights.cast_shadow[source_ok[shadowed]]
    visible = np.ones((len(idx), 3))           # V(x, y): 0 blocked, a transparent layer's tint (shadows.py)
    test = slice(None) if casts.all() else np.flatnonzero(casts)
    if casts.any():
        state = None if si.ray_state is None else ray_state.shadow({k: take(v, take(idx, test))
                                                                    for k, v in si.ray_state.items()})
        visible[test] = shadows.transmittance(scene, take(o, test), take(d, test), t_max[test], state)
    lit = max_rgb(visible) > 0.0
    idx, visible = idx[lit], visible[lit]
    if len(idx) >= 0.75 * len(wi):      # most rows lit: evaluate every row rather than gather the BSDF record
        f, pdf_bsdf = principled.evaluate(bsdf, wi)
        f, pdf_bsdf = take(f, idx), pdf_bsdf[idx]
    else:
        f, pdf_bsdf = principled.evaluate(bsdf.take(idx), take(wi, idx))
    w = mis.light_weight(ls.pdf[idx], pdf_bsdf, ls.is_delta[idx])
    contrib[idx] = f * (cos_x[idx] * w / ls.pdf[idx])[:, None] * take(ls.Li, idx) * visible
    return contrib
