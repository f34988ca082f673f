"""A material's BSDF at a path vertex: the sum of its lobes (scene.Materials), one lobe sampled per vertex.

    f(wo, wi) = k (c (f_diffuse (1 - A_spec) + f_specular + f_metal + f_glass) + f_coat) + f_sheen + f_transparent
                                                                                                          [sr⁻¹]

    f_diffuse   rho / pi                                          Lambertian base
    f_specular  tint F_dielectric(wo.wm, eta_layer) D G2 / (4 |cos θo| |cos θi|)   dielectric reflection layer
    f_metal     (F0 + (F90 - F0)(1 - wo.wm)^5) D G2 / (4 |cos θo| |cos θi|)     conductor (Schlick)
    f_glass     tint x dielectric.eval_f (reflection and refraction; radiance form)
    f_coat      w F_dielectric(wo.wm, eta_coat) D G2 / (4 |cos θo| |cos θi|)     the clear coat on top
    c           what the coat leaves below it: (1 - A_coat) x its tint's absorption (layering.py)
    f_sheen     w A_sheen(cos θo, r) D_ltc(wi) / cos θi     microfiber sheen on top of everything (sheen.py)
    k           what the sheen leaves below it: 1 - max_c w A_sheen(cos θo) (Cycles' order: sheen, coat, base);
                1 for a Sheen BSDF node's sheen (Materials.sheen_layer 0), which Cycles adds to the other closures

Smooth lobes (alpha < 1e-4: mirror, smooth glass) and the transparent lobe are deltas: only sampling reaches them.
Multiscatter GGX (Blender's default distribution) scales the rough GGX lobes so they keep the energy single
scattering loses between microfacets, and each layer (specular over the base, the coat over everything) takes from
what lies below exactly its tabulated directional albedo A (layering.py), as Cycles layers its Principled BSDF.

Sampling chooses lobe j with probability p_j proportional to the luminance of its weight seen from wo, then
samples it. A rough direction's weight is f |cos θi| / pdf with pdf = sum over rough lobes of p_j pdf_j (one-sample
MIS across lobes), so the estimate does not depend on which lobe drew it; a delta lobe's weight is its own sample
weight times its lobe weight over p_j. Frames: reflection lobes use the shading normal turned toward wo (local
z > 0 on wo's side); the glass lobe uses the outward normal (local z < 0 when the ray is inside), so its eta is the
material's IOR over the outside's.
"""
from dataclasses import dataclass

import numpy as np

from ..sampling.warps import INV_PI, orthonormal_basis, sample_cosine_hemisphere
from ..records import Record
from ..scene import LOBE_FIELDS
from ..vec import LUMINANCE, dot, take
from . import conductor, dielectric, layering, sheen
from .fresnel import fresnel_dielectric

LOBES = ("diffuse", "specular", "metal", "glass", "transparent", "coat", "sheen")
DIFFUSE, SPECULAR, METAL, GLASS, TRANSPARENT, COAT, SHEEN = range(7)
REFLECTION = (SPECULAR, METAL, COAT)    # the GGX reflection lobes: conductor.sample's shape, each its own Fresnel


@dataclass
class BSDFRecord(Record):
    """Per-vertex lobe weights, parameters and frame (rows = path vertices)."""
    s: np.ndarray            # (N, 3) tangent
    t: np.ndarray            # (N, 3) bitangent
    n: np.ndarray            # (N, 3) shading normal on wo's side
    flip: np.ndarray         # (N,) +1 where wo is on the outward side of the surface, -1 inside (glass frame)
    wo: np.ndarray           # (N, 3) local wo (z >= 0 up to the shading-normal terminator)
    diffuse: np.ndarray      # (N, 3) diffuse weight after the specular layer took its share
    spec: np.ndarray         # (N, 3) specular layer tint
    spec_alpha: np.ndarray   # (N,)
    spec_eta: np.ndarray     # (N,)
    spec_scale: np.ndarray   # (N, 3) Multiscatter GGX energy scale s(cos θo) of the specular layer (1: single)
    metal_f0: np.ndarray     # (N, 3)
    metal_f90: np.ndarray    # (N, 3)
    metal_alpha: np.ndarray  # (N,)
    metal_scale: np.ndarray  # (N, 3) Multiscatter GGX energy scale s(cos θo) of the metal (1: single scattering)
    glass: np.ndarray        # (N, 3) tint x the Multiscatter GGX scale 1 / E_glass(cos θo) (1: single, smooth)
    glass_scale: np.ndarray  # (N,) that scale, to recover the tint (Transmission Color)
    glass_alpha: np.ndarray  # (N,)
    glass_eta: np.ndarray    # (N,)
    transparent: np.ndarray  # (N, 3)
    coat: np.ndarray         # (N, 3) clear coat weight (grey)
    coat_alpha: np.ndarray   # (N,)
    coat_eta: np.ndarray     # (N,) IOR of the coat relative to the outside
    coat_scale: np.ndarray   # (N, 3) Multiscatter GGX scale of the coat (1: single scattering, smooth)
    sheen: np.ndarray = None    # (N, 3) sheen weight x tint x its albedo A(cos θo): what the sheen reflects
    sheen_a: np.ndarray = None  # (N,) LTC parameters of the sheen lobe at cos θo (sheen.py)
    sheen_b: np.ndarray = None  # (N,)
    p: np.ndarray = None     # (N, 7) lobe selection probabilities (rows of zeros: the surface absorbs all)
    active: tuple = ()       # lobe indices present anywhere in the scene (others are skipped: pruning)
    smooth: np.ndarray = None  # (N, 3) local interpolated (unmapped) normal on rows whose normal a normal or bump
                               #   map moved, exactly (0, 0, 0) elsewhere; None: no row is mapped
    bump_correction: np.ndarray = None  # (N,) the material's Bump Map Correction: 0 off, 1 Cycles 4.5+'s term,
                                        #   2 Cycles 4.2's (bump_shadowing)
    sampled_lobe: np.ndarray = None  # (N,) int, the lobe ``sample`` chose at each row (-1: none), set by sample
    nd: np.ndarray = None    # (N, 3) local normal of the diffuse lobe where it differs from n (Cycles keeps the
                             #   diffuse closure on the unbent shading normal); exactly (0, 0, 1) elsewhere;
                             #   None: the diffuse lobe is on n at every row
    nc: np.ndarray = None    # (N, 3) local normal of the coat lobe where it differs from n (the Principled BSDF's
                             #   Coat Normal); exactly (0, 0, 1) elsewhere; None: the coat is on n at every row

    @property
    def side_normal(self):
        """(N, 3) world normal that, with the geometric one, bounds the directions that may leave the vertex
        (integrators/path.py consistent_side): n, or on split rows the diffuse lobe's unbent normal."""
        if self.nd is None:
            return self.n
        split = self.nd[:, 2] != 1.0
        return np.where(split[:, None], _world(self, self.nd), self.n)

    @property
    def has_rough(self):
        """(N,) rows where some lobe with a density (not a delta) can be chosen: next-event estimation helps."""
        rough = np.zeros(len(self.p), bool)
        for j, delta in ((DIFFUSE, None), (SPECULAR, self.spec_alpha), (METAL, self.metal_alpha),
                         (GLASS, self.glass_alpha), (COAT, self.coat_alpha), (SHEEN, None)):
            if j in self.active:
                rough |= (self.p[:, j] > 0) & (True if delta is None else delta >= 1e-4)
        return rough


def active_lobes(materials, used=None, prune=True):
    """Lobe kinds a scene's materials use (all of them when pruning is off)."""
    if not prune:
        return tuple(range(len(LOBES)))
    counts = materials.lobe_counts(used)
    present = {DIFFUSE: counts["diffuse"], SPECULAR: int(np.any(materials.specular_tint.max(axis=1) > 0)),
               METAL: int(np.any(np.maximum(materials.metal_f0, materials.metal_f90).max(axis=1) > 0)),
               GLASS: counts["glass"], TRANSPARENT: counts["transparent"],
               COAT: int(np.any(materials.coat.max(axis=1) > 0)),
               SHEEN: int(np.any(materials.sheen.max(axis=1) > 0))}
    return tuple(j for j in range(len(LOBES)) if present[j])


def _local(rec, w):
    out = np.empty((len(w), 3))
    out[:, 0], out[:, 1], out[:, 2] = dot(w, rec.s), dot(w, rec.t), dot(w, rec.n)
    return out


def _world(rec, w):
    return w[:, 0:1] * rec.s + w[:, 1:2] * rec.t + w[:, 2:3] * rec.n


def _schlick(f0, f90, cos):
    c = np.clip(1.0 - cos, 0.0, 1.0)[:, None]
    c2 = c * c
    return f0 + (f90 - f0) * (c2 * c2 * c)        # (1 - cos)^5 as products: the kernels' order, no pow()


def valid_reflection_normal(ns, ng, wo):
    """Bend a shading normal so the mirror direction of wo stays above the geometric surface.

    Near a smooth-shaded silhouette the reflection of wo about ns can point into the facet (a black rim on mirror
    and glass spheres). Where it would, the normal is replaced by the half vector of wo and R', the reflection
    pulled just above the surface in the plane of R and ng (Cycles does the same, ensure_valid_reflection).
    ns, ng (N, 3) unit on wo's side; wo (N, 3) unit.
    """
    cos_o = dot(wo, ns)
    R = 2.0 * cos_o[:, None] * ns - wo
    height = dot(R, ng)
    threshold = np.minimum(0.9 * dot(wo, ng), 0.01)
    bad = height < threshold
    if not bad.any():
        return ns
    Rb, nb, hb, th = R[bad], ng[bad], height[bad], threshold[bad]
    tangent = Rb - hb[:, None] * nb
    t_len = np.linalg.norm(tangent, axis=1, keepdims=True)
    tangent = np.where(t_len > 1e-12, tangent / np.maximum(t_len, 1e-300), 0.0)
    R_new = np.sqrt(np.maximum(1.0 - th * th, 0.0))[:, None] * tangent + th[:, None] * nb
    n_new = wo[bad] + R_new
    n_len = np.linalg.norm(n_new, axis=1, keepdims=True)
    out = ns.copy()
    out[bad] = np.where(n_len > 1e-12, n_new / np.maximum(n_len, 1e-300), nb)
    return out


def prepare(materials, row, ns, wo, front, active, ng=None, values=None, nd=None, smooth=None, nc=None):
    """The BSDFRecord of material rows ``row`` at vertices with shading normal ns (on wo's side), wo (world) and
    ``front`` (wo on the side the triangle's winding faces). With the geometric normal ng (on wo's side) the
    shading normal is first made valid for reflection (valid_reflection_normal). ``nd`` (world, unit) is the
    diffuse lobe's own normal where it must stay unbent (as Cycles' diffuse closure does); with ng it defaults
    to ns as given, so the diffuse lobe keeps the interpolated normal wherever the glossy ones are bent.
    ``smooth`` (world, unit): the interpolated normal before a normal or bump map, where one moved ns: the diffuse
    lobe then gets Cycles' bump shadowing term (bump_shadowing). ``nc`` (world, unit): the coat lobe's own normal
    (Coat Normal), made valid for reflection like ns; the coat's albedo, and so what it leaves to the layers below,
    is taken at wo's cosine about it, as Cycles builds the coat closure on its own normal."""
    if ng is not None and nc is not None:
        nc = valid_reflection_normal(nc, ng, wo)
    if ng is not None:
        nd = ns if nd is None else nd
        ns = valid_reflection_normal(ns, ng, wo)
    s, t = orthonormal_basis(ns)
    m = materials

    # per-hit values of textured fields (shader programs, integrators/shading.py) replace the rows' gather
    per_hit = {} if values is None else {id(getattr(m, name)): v for name, v in values.items() if hasattr(m, name)}

    def pick(a):
        return per_hit[id(a)] if id(a) in per_hit else take(a, row)

    def gather(lobe):                      # a lobe's Materials fields (scene.LOBE_FIELDS), None if pruned
        rgb, scalars = LOBE_FIELDS[LOBES[lobe]]
        return [pick(getattr(m, name)) if lobe in active else None for name in (*rgb, *scalars)]

    spec, spec_alpha, spec_eta, spec_ms = gather(SPECULAR)
    metal_f0, metal_f90, metal_alpha, metal_ms = gather(METAL)
    glass, glass_alpha, glass_eta, glass_ms = gather(GLASS)
    (transparent,) = gather(TRANSPARENT)
    coat, coat_tint, coat_alpha, coat_eta, coat_ms = gather(COAT)
    sheen_w, sheen_rough, sheen_layer = gather(SHEEN)
    rec = BSDFRecord(s=s, t=t, n=ns, flip=np.where(front, 1.0, -1.0), wo=None, diffuse=pick(m.albedo),
                     spec=spec, spec_alpha=spec_alpha, spec_eta=spec_eta, spec_scale=None, metal_f0=metal_f0,
                     metal_f90=metal_f90, metal_alpha=metal_alpha, metal_scale=None, glass=glass,
                     glass_scale=None, glass_alpha=glass_alpha, glass_eta=glass_eta,
                     transparent=transparent, coat=coat, coat_alpha=coat_alpha, coat_eta=coat_eta,
                     coat_scale=None, p=None, active=tuple(active))
    rec.wo = _local(rec, wo)
    if smooth is not None and DIFFUSE in rec.active:
        diffuse_n = ns if nd is None else nd
        mapped = np.any(smooth != diffuse_n, axis=1)
        if mapped.any():
            rec.smooth = np.zeros((len(ns), 3))
            rec.smooth[mapped] = _local(_Frame(s[mapped], t[mapped], ns[mapped]), smooth[mapped])
            rec.bump_correction = take(m.bump_correction, row)
    if nd is not None and DIFFUSE in rec.active:
        rec.nd = _lobe_normal(nd, ns, s, t)
    cos_o = np.clip(rec.wo[:, 2], 0.0, 1.0)
    cos_coat = cos_o
    if nc is not None and COAT in rec.active:
        rec.nc = _lobe_normal(nc, ns, s, t)
        if rec.nc is not None:
            cos_coat = np.clip(dot(rec.wo, rec.nc), 0.0, 1.0)
    weight = np.zeros((len(row), len(LOBES)))
    spec_albedo = coat_albedo = sheen_below = None
    if SHEEN in rec.active:             # the top layer: what it reflects, everything below it loses (Cycles)
        rec.sheen_a, rec.sheen_b, A = sheen.lookup(cos_o, sheen_rough)
        rec.sheen = sheen_w * A[:, None]
        sheen_below = layering.below_layer(rec.sheen * sheen_layer[:, None])   # a Sheen BSDF node: adds (1)
    if SPECULAR in rec.active:
        spec_albedo, rec.spec_scale = layering.dielectric_layer(cos_o, rec.spec, rec.spec_alpha, rec.spec_eta,
                                                                spec_ms)
        rec.diffuse = rec.diffuse * layering.below_layer(spec_albedo)
    if METAL in rec.active:
        rec.metal_scale = layering.energy_scale(cos_o, rec.metal_alpha, metal_ms,
                                                lambda: rec.metal_f0 + (rec.metal_f90 - rec.metal_f0) / 21.0)
    if GLASS in rec.active:
        rec.glass_scale = layering.glass_scale(rec.wo[:, 2] * rec.flip, rec.glass_alpha, rec.glass_eta, glass_ms)
        rec.glass = rec.glass * rec.glass_scale[:, None]
    if COAT in rec.active:
        coat_albedo, rec.coat_scale = layering.dielectric_layer(cos_coat, rec.coat, rec.coat_alpha, rec.coat_eta,
                                                                coat_ms)
        tint = np.where(rec.coat > 0.0, coat_tint / np.where(rec.coat > 0.0, rec.coat, 1.0), 1.0)
        below = layering.below_layer(coat_albedo) * layering.coat_transmittance(cos_coat, rec.coat, tint,
                                                                                 rec.coat_eta)
        rec.diffuse = rec.diffuse * below
        for name in ("spec", "metal_f0", "metal_f90", "glass"):
            value = getattr(rec, name)
            if value is not None:
                setattr(rec, name, value * below)
        spec_albedo = None if spec_albedo is None else spec_albedo * below
    if SHEEN in rec.active:
        rec.diffuse = rec.diffuse * sheen_below
        for name in ("spec", "metal_f0", "metal_f90", "glass", "coat"):
            value = getattr(rec, name)
            if value is not None:
                setattr(rec, name, value * sheen_below)
        spec_albedo = None if spec_albedo is None else spec_albedo * sheen_below
        coat_albedo = None if coat_albedo is None else coat_albedo * sheen_below
        weight[:, SHEEN] = rec.sheen @ LUMINANCE
    if COAT in rec.active:
        weight[:, COAT] = coat_albedo @ LUMINANCE
    if SPECULAR in rec.active:
        weight[:, SPECULAR] = spec_albedo @ LUMINANCE
    if DIFFUSE in rec.active:
        weight[:, DIFFUSE] = rec.diffuse @ LUMINANCE
    if METAL in rec.active:
        weight[:, METAL] = (_schlick(rec.metal_f0, rec.metal_f90, cos_o) * rec.metal_scale) @ LUMINANCE
    if GLASS in rec.active:
        weight[:, GLASS] = rec.glass @ LUMINANCE
    if TRANSPARENT in rec.active:
        weight[:, TRANSPARENT] = rec.transparent @ LUMINANCE
    total = weight.sum(axis=1, keepdims=True)
    rec.p = np.where(total > 0.0, weight / np.where(total > 0.0, total, 1.0), 0.0)
    return rec


def _lobe_normal(n_lobe, ns, s, t):
    """A lobe's own world normal n_lobe (N, 3) in the local frame (s, t, ns): exactly (0, 0, 1) on the rows where
    it is ns; None when it is ns on every row (the lobe then needs no frame of its own)."""
    split = np.any(n_lobe != ns, axis=1)
    if not split.any():
        return None
    local = np.zeros((len(ns), 3))
    local[:, 2] = 1.0
    local[split] = _local(_Frame(s[split], t[split], ns[split]), n_lobe[split])
    return local


def _reflection_F(rec, j, c, rows=slice(None)):
    """(n, 3) Fresnel x weight x Multiscatter scale of reflection lobe j at cos(wo, wm) = c, on ``rows``."""
    if j == METAL:
        return _schlick(rec.metal_f0[rows], rec.metal_f90[rows], c) * rec.metal_scale[rows]
    weight, eta, scale = ((rec.spec, rec.spec_eta, rec.spec_scale) if j == SPECULAR
                          else (rec.coat, rec.coat_eta, rec.coat_scale))
    return fresnel_dielectric(c, eta[rows])[:, None] * weight[rows] * scale[rows]


def _reflection_alpha(rec, j):
    return {SPECULAR: rec.spec_alpha, METAL: rec.metal_alpha, COAT: rec.coat_alpha}[j]


def _diffuse_local(rec, wo, wi, same_side):
    """Lambert's f (N, 3) and cosine pdf (N,) for local directions. On a split row (rec.nd: the diffuse normal is not
    the frame's) f carries the ratio of its cosine to the frame's, cos_d / |cos θi|, so that the f |cos θi| the
    integrator forms is rho / pi max(cos_d, 0), Cycles' diffuse closure on its own normal (no test of wo's side)."""
    f = rec.diffuse * (INV_PI * same_side)[:, None]
    pdf = np.where(same_side, wi[:, 2] * INV_PI, 0.0)
    if rec.nd is None:
        return _bumped(rec, wi, f, pdf)
    split = rec.nd[:, 2] != 1.0
    cos_d = dot(wi, rec.nd)
    cos_i = np.abs(wi[:, 2])
    lit = split & (cos_d > 0.0) & (cos_i > 1e-12)
    ratio = np.where(lit, cos_d / np.where(lit, cos_i, 1.0), 0.0)
    f = np.where(split[:, None], rec.diffuse * (INV_PI * ratio)[:, None], f)
    pdf = np.where(split, np.where(cos_d > 0.0, cos_d * INV_PI, 0.0), pdf)
    return _bumped(rec, wi, f, pdf)


def _bumped(rec, wi, f, pdf):
    """The diffuse f and pdf with Cycles' bump shadowing term on the rows a normal map moved (rec.smooth)."""
    if rec.smooth is None:
        return f, pdf
    n = np.zeros((len(wi), 3))
    n[:, 2] = 1.0
    if rec.nd is not None:
        n = np.where((rec.nd[:, 2] != 1.0)[:, None], rec.nd, n)
    mapped = np.any(rec.smooth != 0.0, axis=1)
    g = np.where(mapped, bump_shadowing(wi, n, np.where(mapped[:, None], rec.smooth, n), rec.bump_correction), 1.0)
    return f * g[:, None], np.where(g > 0.0, pdf, 0.0)


def bump_shadowing(wi, n, ns, correction):
    """Cycles' bump shadowing term (N,) for a diffuse lobe on a mapped normal n below the interpolated ns (all unit,
    one frame). ``correction`` 1 (Cycles 4.5 and later): 0 where wi and n lie on different sides of the smooth
    surface (light through the back of the geometry), else Smith's GGX G1(cos_i) of a roughness that grows with
    the map's tilt, alpha^2 = min(tan^2(n, ns) / 8, 1), cos_i = |ns . wi| (Conty Estevez, Lecocq, Stein 2019).
    2 (Cycles 4.2): g = (ns . wi) / ((n . wi)(ns . n)), 1 for g >= 1, 0 for g < 0, else g + g^2 - g^3 (Chiang, Li,
    Burley 2019). 0: only the rejection of the 4.5 term."""
    chiang = _chiang(wi, n, ns)
    cos_si, cos_sn, cos_ni = dot(ns, wi), dot(ns, n), dot(n, wi)
    reject = cos_si * cos_sn * cos_ni < 0.0
    cos_i, cos_d = np.abs(cos_si), np.abs(cos_sn)
    safe_d = np.where(cos_d > 0.0, cos_d, 1.0)
    alpha2 = np.clip(0.125 * (1.0 / (safe_d * safe_d) - 1.0), 0.0, 1.0)
    safe_i = np.where(cos_i > 0.0, cos_i, 1.0)
    g1 = 2.0 / (1.0 + np.sqrt(1.0 + alpha2 * (1.0 - safe_i * safe_i) / (safe_i * safe_i)))
    g = np.where((cos_d >= 1.0) | (cos_i >= 1.0), 1.0, np.where(cos_i < 1e-6, 0.0, g1))
    g = np.where(correction > 0.0, g, 1.0)
    return np.where(correction == 2.0, chiang, np.where(reject, 0.0, g))


def _chiang(wi, n, ns):
    cos_ni = dot(n, wi)
    ns = np.where((cos_ni < 0.0)[:, None], -ns, ns)
    den = cos_ni * dot(ns, n)
    g = np.where(den != 0.0, dot(ns, wi) / np.where(den != 0.0, den, 1.0), 0.0)
    g2 = g * g
    return np.where(g >= 1.0, 1.0, np.where(g < 0.0, 0.0, -g2 * g + g2 + g))


class _Frame:
    """s, t, n of some rows (for _local)."""

    def __init__(self, s, t, n):
        self.s, self.t, self.n = s, t, n


def _eval_local(rec, wo, wi):
    """Sum of the rough lobes' f (N, 3) and of p_j pdf_j (N,) for local directions."""
    n = len(wo)
    f, pdf = np.zeros((n, 3)), np.zeros(n)
    ones = np.ones((n, 3))
    same_side = (wo[:, 2] > 0.0) & (wi[:, 2] > 0.0)
    if DIFFUSE in rec.active:
        f_d, pdf_d = _diffuse_local(rec, wo, wi, same_side)
        f += f_d
        pdf += rec.p[:, DIFFUSE] * pdf_d
    for j in REFLECTION:
        if j not in rec.active:
            continue
        alpha = _reflection_alpha(rec, j)
        wo_j, wi_j = (wo, wi) if j != COAT or rec.nc is None else (_into(rec.nc, wo), _into(rec.nc, wi))
        shape = conductor.eval_f(alpha, ones, wo_j, wi_j)                # D G2 / (4 cos cos), F = 1
        wm = wo + wi
        wm /= np.maximum(np.linalg.norm(wm, axis=1, keepdims=True), 1e-300)
        c = np.clip(dot(wo, wm), 0.0, 1.0)
        f += shape * _reflection_F(rec, j, c)
        pdf += np.where(rec.p[:, j] > 0, rec.p[:, j] * conductor.pdf(alpha, wo_j, wi_j), 0.0)
    if SHEEN in rec.active:
        f += sheen.eval_f(rec.sheen, rec.sheen_a, rec.sheen_b, wo, wi)
        pdf += np.where(rec.p[:, SHEEN] > 0, rec.p[:, SHEEN] * sheen.pdf(rec.sheen_a, rec.sheen_b, wo, wi), 0.0)
    if GLASS in rec.active:
        wo_g = np.concatenate([wo[:, :2], wo[:, 2:3] * rec.flip[:, None]], axis=1)
        wi_g = np.concatenate([wi[:, :2], wi[:, 2:3] * rec.flip[:, None]], axis=1)
        f += rec.glass * dielectric.eval_f(rec.glass_alpha, rec.glass_eta, wo_g, wi_g)
        pdf += np.where(rec.p[:, GLASS] > 0, rec.p[:, GLASS] * dielectric.pdf(rec.glass_alpha, rec.glass_eta,
                                                                              wo_g, wi_g), 0.0)
    return f, pdf


def evaluate(rec, wi):
    """f (N, 3) of the rough lobes and the pdf (N,) with which ``sample`` draws world direction wi."""
    if rec.active == (DIFFUSE,) and rec.smooth is None:   # Lambert alone: one dot, not a frame
        cos_i = dot(wi, rec.n)
        same_side = (rec.wo[:, 2] > 0.0) & (cos_i > 0.0)
        return (rec.diffuse * (INV_PI * same_side)[:, None],
                rec.p[:, DIFFUSE] * np.where(same_side, cos_i * INV_PI, 0.0))
    return _eval_local(rec, rec.wo, _local(rec, wi))


def lobe_colors(rec):
    """(diffuse, glossy, transmission) colors (N, 3) of each vertex's lobes seen from wo: the diffuse weight after
    the specular layer, plus the sheen's albedo (Cycles labels the sheen diffuse), the specular layer's and the
    metal's Fresnel reflectance at cos θo, the glass tint."""
    n = len(rec.p)
    cos_o = np.clip(rec.wo[:, 2], 0.0, 1.0)
    glossy = np.zeros((n, 3))
    for j in REFLECTION:
        if j in rec.active:
            glossy += _reflection_F(rec, j, cos_o)
    transmission = rec.glass / rec.glass_scale[:, None] if GLASS in rec.active else np.zeros((n, 3))
    if TRANSPARENT in rec.active:
        transmission += rec.transparent
    diffuse = rec.diffuse + rec.sheen if SHEEN in rec.active else rec.diffuse.copy()
    return diffuse, glossy, transmission


def eta_scale(rec, wi):
    """(N,) etap^2 of rows whose wi crossed the surface (1 elsewhere): the factor by which refraction scaled
    radiance, which Russian roulette undoes so that paths inside glass are not killed for it (pbrt's etaScale)."""
    if GLASS not in rec.active:
        return np.ones(len(wi))
    crossed = dot(wi, rec.n) < 0.0
    etap = np.where(rec.flip > 0, rec.glass_eta, 1.0 / rec.glass_eta)
    return np.where(crossed & (rec.glass @ LUMINANCE > 0), etap * etap, 1.0)


def sample(rec, u_lobe, u):
    """One direction per vertex: (wi world (N, 3), weight (N, 3) = f |cos θi| / pdf, pdf (N,), is_delta (N,)).

    u_lobe (N,) picks the lobe and is reused, rescaled, by the glass lobe for reflect-or-refract (None when the
    diffuse lobe is the only one); u (N, 2).
    Rows that choose nothing (all lobe weights 0) get weight 0.
    """
    if rec.active == (DIFFUSE,) and rec.smooth is None:
        return _sample_diffuse(rec, u)
    n = len(u)
    u_lobe = np.zeros(n) if u_lobe is None else np.asarray(u_lobe, np.float64)
    cdf = np.cumsum(rec.p, axis=1)
    last = SHEEN if SHEEN in rec.active else COAT        # without sheen: the six-lobe choice, bit for bit
    lobe = np.minimum(np.sum(u_lobe[:, None] >= cdf[:, :last + 1], axis=1), last)
    absorbed = cdf[:, -1] <= 0.0
    lo = np.take_along_axis(np.concatenate([np.zeros((n, 1)), cdf], axis=1), lobe[:, None], axis=1)[:, 0]
    p_lobe = rec.p[np.arange(n), lobe]
    u_re = np.clip((u_lobe - lo) / np.where(p_lobe > 0, p_lobe, 1.0), 0.0, 1.0 - 1e-12)
    wi = np.zeros((n, 3))
    wi[:, 2] = 1.0
    weight, pdf_out, is_delta = np.zeros((n, 3)), np.zeros(n), np.zeros(n, bool)
    lobe_weight = np.zeros((n, 3))          # delta lobes: their own sample weight x lobe weight
    lost = np.zeros(n, bool)                # the chosen lobe lost its sample (e.g. reflected below the horizon)
    wo = rec.wo
    ones = np.ones((n, 3))
    for j in rec.active:
        rows = np.flatnonzero((lobe == j) & ~absorbed)
        if len(rows) == 0:
            continue
        if j == DIFFUSE:
            wi[rows] = sample_cosine_hemisphere(u[rows])
            if rec.nd is not None:          # split rows: the cosine lobe about the diffuse normal
                split = rows[rec.nd[rows, 2] != 1.0]
                if len(split):
                    wi[split] = _about(rec.nd[split], sample_cosine_hemisphere(u[split]))
        elif j == SHEEN:
            wi[rows] = sheen.sample(rec.sheen[rows], rec.sheen_a[rows], rec.sheen_b[rows], wo[rows], u[rows])[0]
        elif j in REFLECTION:
            alpha = _reflection_alpha(rec, j)[rows]
            coat_frame = j == COAT and rec.nc is not None
            wo_j = _into(rec.nc[rows], wo[rows]) if coat_frame else wo[rows]
            w_j, wt, pdf_j, delta = conductor.sample(alpha, ones[rows], wo_j, u_re[rows], u[rows])
            wi[rows], is_delta[rows] = (_about(rec.nc[rows], w_j) if coat_frame else w_j), delta
            lost[rows] = ~delta & (pdf_j <= 0.0)
            lobe_weight[rows] = wt * _reflection_F(rec, j, np.clip(wo_j[:, 2], 0.0, 1.0), rows)
        elif j == GLASS:
            flip = rec.flip[rows][:, None]
            wo_g = np.concatenate([wo[rows, :2], wo[rows, 2:3] * flip], axis=1)
            w_g, wt, pdf_j, delta = dielectric.sample(rec.glass_alpha[rows], rec.glass_eta[rows], wo_g,
                                                      u_re[rows], u[rows])
            wi[rows] = np.concatenate([w_g[:, :2], w_g[:, 2:3] * flip], axis=1)
            is_delta[rows] = delta
            lost[rows] = ~delta & (pdf_j <= 0.0)
            lobe_weight[rows] = wt * rec.glass[rows]
        else:  # TRANSPARENT
            wi[rows] = -wo[rows]
            is_delta[rows] = True
            lobe_weight[rows] = rec.transparent[rows]
    # A lost sample carries no weight whatever the other lobes' densities there: its mass is the lobe's loss.
    absorbed = absorbed | lost
    delta_rows = np.flatnonzero(is_delta & ~absorbed)
    weight[delta_rows] = lobe_weight[delta_rows] / p_lobe[delta_rows, None]
    # Rows whose only lobe is the diffuse one: f |cos| / pdf = rho exactly (no rounding through pi and cos), the
    # same bits whether or not other lobes exist elsewhere in the scene.
    only_diffuse = (rec.p[:, DIFFUSE] == 1.0) & ~absorbed
    if rec.nd is not None:                  # split rows go through _eval_local (their cosines differ)
        only_diffuse &= rec.nd[:, 2] == 1.0
    if rec.smooth is not None:              # and so do mapped rows (the bump shadowing term)
        only_diffuse &= ~np.any(rec.smooth != 0.0, axis=1)
    d_rows = np.flatnonzero(only_diffuse)
    if len(d_rows):
        up = (wo[d_rows, 2] > 0.0) & (wi[d_rows, 2] > 0.0)
        weight[d_rows] = rec.diffuse[d_rows] * up[:, None]
        pdf_out[d_rows] = np.where(up, wi[d_rows, 2] * INV_PI, 0.0)
    rough_rows = np.flatnonzero(~is_delta & ~absorbed & ~only_diffuse)
    if len(rough_rows):
        sub = rec.take(rough_rows)
        f, pdf = _eval_local(sub, wo[rough_rows], wi[rough_rows])
        ok = pdf > 0.0
        cos_i = np.abs(wi[rough_rows, 2])
        weight[rough_rows] = np.where(ok[:, None], f * (cos_i / np.where(ok, pdf, 1.0))[:, None], 0.0)
        pdf_out[rough_rows] = pdf
    rec.sampled_lobe = np.where(cdf[:, -1] <= 0.0, -1, lobe)
    return _world(rec, wi), weight, pdf_out, is_delta


def _about(n, w):
    """Local directions w (N, 3) about the z axis turned to be about the unit vectors n (N, 3)."""
    s, t = orthonormal_basis(n)
    return w[:, 0:1] * s + w[:, 1:2] * t + w[:, 2:3] * n


def _into(n, w):
    """The inverse of _about: directions w (N, 3) in the frame about the unit vectors n (N, 3), n as z."""
    s, t = orthonormal_basis(n)
    return np.stack([dot(w, s), dot(w, t), dot(w, n)], axis=1)


def _sample_diffuse(rec, u):
    """``sample`` for scenes whose only lobe is the diffuse one: a cosine-weighted wi, weight = rho exactly."""
    wi = sample_cosine_hemisphere(u)
    up = (rec.wo[:, 2] > 0.0) & (wi[:, 2] > 0.0) & (rec.p[:, DIFFUSE] > 0.0)
    weight = rec.diffuse * up[:, None]
    pdf = np.where(up, wi[:, 2] * INV_PI, 0.0)
    rec.sampled_lobe = np.where(rec.p[:, DIFFUSE] > 0.0, DIFFUSE, -1)
    return _world(rec, wi), weight, pdf, np.zeros(len(wi), bool)
