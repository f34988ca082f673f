"""The Principled BSDF (bsdfs/principled.py) per row, compiled: setup, sample, evaluate and the record's queries.

    f(wo, wi) = k (c (f_diffuse (1 - A_spec) + f_specular + f_metal + f_glass) + f_coat) + f_sheen + f_transparent
                                                                                                          [sr⁻¹]

with the lobes of principled.py (diffuse, specular, metal, glass, transparent, coat, sheen) and their energy shared
seen from wo by bsdf_layers.setup. Sampling picks lobe j with probability p_j and samples it; a rough direction's
weight is f |cos θi| / pdf with pdf = sum_j p_j pdf_j (solid angle, one-sample MIS across the rough lobes), a delta
lobe's weight is its own sample weight x its lobe weight / p_j. Every function is one row of its NumPy twin on the
same inputs and the same uniform numbers (tests/core/test_kernels_bsdf.py holds them together).

The record (bsdf_record.REC_SIZE float64) holds the frame, the lobes' weights, parameters and probabilities. Modules:

    bsdf_record.py      the record's layout, pack_materials / MaterialTable, frame transforms
    bsdf_layers.py      setup: the frame (smooth-shading bend, diffuse normal), the layers, the lobe probabilities
    bsdf_microfacet.py  warps, GGX, Fresnel, the reflection lobe (specular, metal, coat), the sheen lobe
    bsdf_dielectric.py  the glass lobe, rough and smooth, index-matched
    bsdf_tables.py      the Multiscatter GGX albedo tables and the sheen LTC table

A shader program's per-hit values (textures, kernels/programs.py) reach ``setup_row`` as rows of the material table's
layout, a normal map as its ``ns`` with the interpolated normal as ``interp`` (the bump shadowing term of the diffuse
lobe: SMOOTH, BUMP_CORRECTION), a Coat Normal as its ``nc`` (the coat lobe in its own frame: NC).
"""
import math

from .bsdf_dielectric import glass_eval, glass_sample
from .bsdf_layers import setup, setup_row
from .bsdf_microfacet import (ALPHA_DELTA, INV_PI, about, cosine_hemisphere, fresnel_dielectric, into, ndot,
                              reflection_pdf, reflection_sample, reflection_shape, schlick, sheen_pdf, sheen_sample,
                              sheen_shape)
from .bsdf_record import (BUMP_CORRECTION, COAT, COAT_ALPHA, COAT_ETA, COAT_SCALE, COAT_W, DIFFUSE, DIFFUSE_W, FLIP,
                          GLASS, GLASS_ALPHA, GLASS_ETA, GLASS_SCALE, GLASS_W, METAL, METAL_ALPHA, METAL_F0,
                          METAL_F90, METAL_SCALE, N, NC, ND, P, REC_SIZE, SHEEN, SHEEN_A, SHEEN_B, SHEEN_W, SMOOTH,
                          SPEC, SPECULAR, SPEC_ALPHA, SPEC_ETA, SPEC_SCALE, TRANSPARENT, TRANSPARENT_W, WO,
                          MaterialTable, coat_split, diffuse_only, get3, is_active, luminance, mapped,
                          pack_materials, split, to_local, to_world)
from .jit import kernel, step
from .vec3 import add, mul, normalize, scale

__all__ = ["MaterialTable", "pack_materials", "REC_SIZE", "setup", "setup_row", "sample", "evaluate", "has_rough",
           "shading_normal", "side_normal", "eta_scale", "lobe_colors"]

_ZERO = (0.0, 0.0, 0.0)


@kernel
def _reflection_alpha(rec, j):
    return rec[SPEC_ALPHA] if j == SPECULAR else (rec[METAL_ALPHA] if j == METAL else rec[COAT_ALPHA])


@kernel
def _reflection_F(rec, j, c):
    """Fresnel x weight x Multiscatter scale of reflection lobe j at cos(wo, wm) = c: Schlick from F0 to F90
    (metal), or F_dielectric(c, eta) x tint (specular, coat)."""
    if j == METAL:
        return mul(schlick(get3(rec, METAL_F0), get3(rec, METAL_F90), c), get3(rec, METAL_SCALE))
    if j == SPECULAR:
        return mul(scale(get3(rec, SPEC), fresnel_dielectric(c, rec[SPEC_ETA])), get3(rec, SPEC_SCALE))
    return mul(scale(get3(rec, COAT_W), fresnel_dielectric(c, rec[COAT_ETA])), get3(rec, COAT_SCALE))


@step
def _weightless(rec, j):
    """Reflection lobe j has no weight on this row (its tint, or F0 and F90, all exactly 0: a Lambertian floor in a
    scene with metals): its f = 0 x a finite shape adds exactly +0 and its pdf term is 0 (p_j = 0), so
    ``_eval_local`` skips it and sums the same bits as NumPy's evaluation of every lobe."""
    if j == METAL:
        return _zero3(rec, METAL_F0) and _zero3(rec, METAL_F90)
    return _zero3(rec, SPEC if j == SPECULAR else COAT_W)


@step
def _zero3(rec, k):
    return rec[k] == 0.0 and rec[k + 1] == 0.0 and rec[k + 2] == 0.0


@kernel
def _chiang(wi, n, ns):
    """Cycles 4.2's bump shadowing term (principled._chiang)."""
    cos_ni = ndot(n, wi)
    if cos_ni < 0.0:
        ns = (-ns[0], -ns[1], -ns[2])
    den = cos_ni * ndot(ns, n)
    g = ndot(ns, wi) / den if den != 0.0 else 0.0
    g2 = g * g
    return 1.0 if g >= 1.0 else (0.0 if g < 0.0 else -g2 * g + g2 + g)


@kernel
def bump_shadowing(wi, n, ns, correction):
    """Cycles' bump shadowing term for a diffuse lobe on a mapped normal n below the interpolated ns (local, unit;
    principled.bump_shadowing): correction 1, 0 where wi and n lie on different sides of the smooth surface, else
    Smith's G1(|ns . wi|) of alpha^2 = min(tan^2(n, ns) / 8, 1); 2, Chiang et al.'s term; 0, the rejection only."""
    chiang = _chiang(wi, n, ns)
    cos_si, cos_sn, cos_ni = ndot(ns, wi), ndot(ns, n), ndot(n, wi)
    reject = cos_si * cos_sn * cos_ni < 0.0
    cos_i, cos_d = abs(cos_si), abs(cos_sn)
    safe_d = cos_d if cos_d > 0.0 else 1.0
    alpha2 = min(max(0.125 * (1.0 / (safe_d * safe_d) - 1.0), 0.0), 1.0)
    safe_i = cos_i if cos_i > 0.0 else 1.0
    g1 = 2.0 / (1.0 + math.sqrt(1.0 + alpha2 * (1.0 - safe_i * safe_i) / (safe_i * safe_i)))
    g = 1.0 if (cos_d >= 1.0 or cos_i >= 1.0) else (0.0 if cos_i < 1e-6 else g1)
    if not correction > 0.0:
        g = 1.0
    if correction == 2.0:
        return chiang
    return 0.0 if reject else g


@kernel
def _diffuse_local(rec, wi, same_side):
    """Lambert: (f = rho / pi, pdf = cos θi / pi per sr) where wo and wi are above n; on a split row (own normal nd)
    f = rho / pi max(cos_d, 0) / |cos θi| (so f |cos θi| is Lambert about nd) and pdf = max(cos_d, 0) / pi. Where a
    normal map moved the lobe's normal (mapped), f x the bump shadowing term g, and pdf 0 where g is 0."""
    rho = get3(rec, DIFFUSE_W)
    if not split(rec):
        f, pdf = scale(rho, INV_PI * (1.0 if same_side else 0.0)), (wi[2] * INV_PI if same_side else 0.0)
    else:
        cos_d = ndot(wi, get3(rec, ND))
        cos_i = abs(wi[2])
        ratio = cos_d / cos_i if (cos_d > 0.0 and cos_i > 1e-12) else 0.0
        f, pdf = scale(rho, INV_PI * ratio), (cos_d * INV_PI if cos_d > 0.0 else 0.0)
    if mapped(rec):
        g = bump_shadowing(wi, get3(rec, ND), get3(rec, SMOOTH), rec[BUMP_CORRECTION])
        f = (f[0] * g, f[1] * g, f[2] * g)
        if not g > 0.0:
            pdf = 0.0
    return f, pdf


@kernel
def _eval_local(rec, wo, wi):
    """(f, pdf): the sum of the rough lobes' f (sr⁻¹, no cosine) and of p_j pdf_j (per sr) for local wo, wi."""
    f, pdf = _ZERO, 0.0
    if is_active(rec, DIFFUSE):
        f_d, pdf_d = _diffuse_local(rec, wi, wo[2] > 0.0 and wi[2] > 0.0)
        f, pdf = add(f, f_d), pdf + rec[P + DIFFUSE] * pdf_d
    for j in (SPECULAR, METAL, COAT):
        if is_active(rec, j) and not _weightless(rec, j):
            alpha = _reflection_alpha(rec, j)
            wo_j, wi_j = wo, wi
            if j == COAT and coat_split(rec):         # the coat's own normal: its shape in its frame
                nc = get3(rec, NC)
                wo_j, wi_j = into(nc, wo), into(nc, wi)
            wm = normalize((wo[0] + wi[0], wo[1] + wi[1], wo[2] + wi[2]))    # |wm| as np.linalg.norm sums it
            c = min(max(ndot(wo, wm), 0.0), 1.0)
            f = add(f, scale(_reflection_F(rec, j, c), reflection_shape(alpha, wo_j, wi_j)))
            if rec[P + j] > 0.0:
                pdf += rec[P + j] * reflection_pdf(alpha, wo_j, wi_j)
    if is_active(rec, SHEEN):
        a, b = rec[SHEEN_A], rec[SHEEN_B]
        f = add(f, scale(get3(rec, SHEEN_W), sheen_shape(a, b, wo, wi)))
        if rec[P + SHEEN] > 0.0:
            pdf += rec[P + SHEEN] * sheen_pdf(a, b, wo, wi)
    if is_active(rec, GLASS):
        flip = rec[FLIP]
        f_g, pdf_g = glass_eval(rec[GLASS_ALPHA], rec[GLASS_ETA], (wo[0], wo[1], wo[2] * flip),
                                (wi[0], wi[1], wi[2] * flip))
        f = add(f, scale(get3(rec, GLASS_W), f_g))
        if rec[P + GLASS] > 0.0:
            pdf += rec[P + GLASS] * pdf_g
    return f, pdf


@kernel
def evaluate(mt, rec, wi):
    """(f, pdf) at world wi: f the rough lobes' BSDF value (3-tuple, sr⁻¹, no cosine), pdf the solid-angle density
    with which ``sample`` draws wi (principled.evaluate). A diffuse-only scene: f = rho / pi, pdf = p_D cos θi / pi."""
    if diffuse_only(rec) and not mapped(rec):
        cos_i = ndot(wi, get3(rec, N))
        same_side = rec[WO + 2] > 0.0 and cos_i > 0.0
        return (scale(get3(rec, DIFFUSE_W), INV_PI * (1.0 if same_side else 0.0)),
                rec[P + DIFFUSE] * (cos_i * INV_PI if same_side else 0.0))
    return _eval_local(rec, get3(rec, WO), to_local(rec, wi))


@kernel
def _choose_lobe(rec, u_lobe):
    """(lobe, p_lobe, u_re, absorbed): lobe j where cdf_{j-1} <= u_lobe < cdf_j (the sheen or coat last), u_lobe
    rescaled to [0, 1) within it, and whether every p_j is 0."""
    last = SHEEN if is_active(rec, SHEEN) else COAT
    c, count = 0.0, 0
    for j in range(7):
        c += rec[P + j]
        if j <= last and u_lobe >= c:
            count += 1
    absorbed = c <= 0.0
    lobe = min(count, last)
    lo = 0.0
    for j in range(lobe):
        lo += rec[P + j]
    p_lobe = rec[P + lobe]
    u_re = min(max((u_lobe - lo) / (p_lobe if p_lobe > 0.0 else 1.0), 0.0), 1.0 - 1e-12)
    return lobe, p_lobe, u_re, absorbed


@kernel
def _sample_lobe(rec, j, wo, u_re, u0, u1):
    """(wi local, is_delta, lost, delta lobe weight) of lobe j alone."""
    if j == DIFFUSE:
        wi = cosine_hemisphere(u0, u1)
        if split(rec):
            wi = about(get3(rec, ND), wi)
        return wi, False, False, _ZERO
    if j == SHEEN:
        return sheen_sample(rec[SHEEN_A], rec[SHEEN_B], wo, u0, u1), False, False, _ZERO
    if j == TRANSPARENT:
        return (-wo[0], -wo[1], -wo[2]), True, False, get3(rec, TRANSPARENT_W)
    if j == GLASS:
        flip = rec[FLIP]
        w_g, wt, pdf_j, delta = glass_sample(rec[GLASS_ALPHA], rec[GLASS_ETA], (wo[0], wo[1], wo[2] * flip), u_re,
                                             u0, u1)
        return (w_g[0], w_g[1], w_g[2] * flip), delta, not delta and pdf_j <= 0.0, scale(get3(rec, GLASS_W), wt)
    coat_frame = j == COAT and coat_split(rec)
    wo_j = into(get3(rec, NC), wo) if coat_frame else wo
    wi, wt, pdf_j, delta = reflection_sample(_reflection_alpha(rec, j), wo_j, u0, u1)
    lobe_weight = scale(_reflection_F(rec, j, min(max(wo_j[2], 0.0), 1.0)), wt)
    if coat_frame:
        wi = about(get3(rec, NC), wi)
    return wi, delta, not delta and pdf_j <= 0.0, lobe_weight


@kernel
def _sample_diffuse(rec, u0, u1):
    """A diffuse-only scene: a cosine-weighted wi, weight = rho exactly, pdf cos θi / pi per sr."""
    wi = cosine_hemisphere(u0, u1)
    up = rec[WO + 2] > 0.0 and wi[2] > 0.0 and rec[P + DIFFUSE] > 0.0
    weight = get3(rec, DIFFUSE_W) if up else _ZERO
    lobe = DIFFUSE if rec[P + DIFFUSE] > 0.0 else -1
    return to_world(rec, wi), weight, (wi[2] * INV_PI if up else 0.0), False, lobe


@kernel
def sample(mt, rec, u_lobe, u0, u1):
    """(wi world, weight = f |cos θi| / pdf, pdf per sr, is_delta, lobe (-1: none)) from u_lobe (the lobe, reused
    by the glass for reflect-or-refract) and (u0, u1) (principled.sample). Rows whose lobes weigh nothing, and lost
    samples, get weight 0; a row whose only lobe is the diffuse one gets weight rho exactly."""
    if diffuse_only(rec) and not mapped(rec):
        return _sample_diffuse(rec, u0, u1)
    lobe, p_lobe, u_re, absorbed = _choose_lobe(rec, u_lobe)
    wo = get3(rec, WO)
    wi, is_delta, lost, lobe_weight = (0.0, 0.0, 1.0), False, False, _ZERO
    if not absorbed and is_active(rec, lobe):
        wi, is_delta, lost, lobe_weight = _sample_lobe(rec, lobe, wo, u_re, u0, u1)
    gone = absorbed or lost
    weight, pdf = _ZERO, 0.0
    if rec[P + DIFFUSE] == 1.0 and not gone and not split(rec) and not mapped(rec):
        if wo[2] > 0.0 and wi[2] > 0.0:
            weight, pdf = get3(rec, DIFFUSE_W), wi[2] * INV_PI
    elif is_delta:
        if not gone:
            weight = (lobe_weight[0] / p_lobe, lobe_weight[1] / p_lobe, lobe_weight[2] / p_lobe)
    elif not gone:
        f, pdf = _eval_local(rec, wo, wi)
        if pdf > 0.0:
            weight = scale(f, abs(wi[2]) / pdf)
    return to_world(rec, wi), weight, pdf, is_delta, (-1 if absorbed else lobe)


@kernel
def has_rough(rec):
    """Some lobe with a density (not a delta) can be chosen here: next-event estimation helps."""
    for j in (DIFFUSE, SHEEN):
        if is_active(rec, j) and rec[P + j] > 0.0:
            return True
    for j, k in ((SPECULAR, SPEC_ALPHA), (METAL, METAL_ALPHA), (GLASS, GLASS_ALPHA), (COAT, COAT_ALPHA)):
        if is_active(rec, j) and rec[P + j] > 0.0 and rec[k] >= ALPHA_DELTA:
            return True
    return False


@kernel
def shading_normal(rec):
    """The record's world shading normal n (on wo's side, bent for the glossy lobes)."""
    return get3(rec, N)


@kernel
def side_normal(rec):
    """The world normal bounding, with the geometric one, the directions that may leave: n, or the diffuse lobe's
    unbent normal on a split row."""
    return to_world(rec, get3(rec, ND)) if split(rec) else get3(rec, N)


@kernel
def eta_scale(rec, wi):
    """etap² where wi crossed a glass surface (1 elsewhere): the radiance scale Russian roulette undoes."""
    if not is_active(rec, GLASS):
        return 1.0
    eta = rec[GLASS_ETA]
    etap = eta if rec[FLIP] > 0.0 else 1.0 / eta
    if ndot(wi, get3(rec, N)) < 0.0 and luminance(get3(rec, GLASS_W)) > 0.0:
        return etap * etap
    return 1.0


@kernel
def lobe_colors(rec):
    """(diffuse, glossy, transmission) seen from wo: diffuse weight + sheen albedo, the reflection lobes' Fresnel
    at cos θo, the glass tint + the transparent weight (principled.lobe_colors)."""
    cos_o = min(max(rec[WO + 2], 0.0), 1.0)
    glossy = _ZERO
    for j in (SPECULAR, METAL, COAT):
        if is_active(rec, j):
            glossy = add(glossy, _reflection_F(rec, j, cos_o))
    transmission = _ZERO
    if is_active(rec, GLASS):
        g, s = get3(rec, GLASS_W), rec[GLASS_SCALE]
        transmission = (g[0] / s, g[1] / s, g[2] / s)
    if is_active(rec, TRANSPARENT):
        transmission = add(transmission, get3(rec, TRANSPARENT_W))
    diffuse = get3(rec, DIFFUSE_W)
    if is_active(rec, SHEEN):
        diffuse = add(diffuse, get3(rec, SHEEN_W))
    return diffuse, glossy, transmission
