"""``setup``: one row of shading.prepare_bsdf / principled.prepare into a scratch record (bsdf_record.py).

The frame: flat shading keeps ns; smooth shading bends the normal of a material with a glossy lobe until the mirror
direction of wo clears the facet (valid_reflection_normal) and keeps the interpolated one for its diffuse lobe (ND),
and a purely Lambertian material keeps ns, with wo replaced by ns where wo is at or below it (shading.prepare_bsdf).

The layers share energy seen from wo, per row, in principled.prepare's order (bsdfs/layering.py):

    sheen       w_s A_sheen(cos θo); the lobes below keep k = 1 - max_c(w_s A_sheen x sheen_layer)
    specular    A_spec = tint E_F(cos θo) s; the diffuse base keeps 1 - max_c A_spec
    metal       s(cos θo) from F_avg = F0 + (F90 - F0) / 21
    glass       tint / E_glass(|cos θo|) (Multiscatter) or tint
    coat        A_coat = w E_F s; the lobes below keep (1 - max_c A_coat) mix(1, tint^(1 / cos θt), w)
    p_j         luminance of lobe j's weight seen from wo over the sum (dimensionless)
"""
import math

from .bsdf_dielectric import is_delta as glass_is_delta
from .bsdf_microfacet import ALPHA_DELTA, f0_from_eta, fresnel_dielectric, ndot, orthonormal_basis, schlick
from .bsdf_record import (ACTIVE, BUMP_CORRECTION, COAT, COAT_ALPHA, COAT_ETA, COAT_SCALE, COAT_W, DIFFUSE,
                          DIFFUSE_W, FLIP, GLASS, GLASS_ALPHA, GLASS_ETA, GLASS_SCALE, GLASS_W, METAL, METAL_ALPHA,
                          METAL_F0, METAL_F90, METAL_SCALE, M_ACTIVE, M_ALBEDO, M_BUMP_CORRECTION, M_COAT,
                          M_COAT_ALPHA, M_COAT_ETA, M_COAT_MS, M_COAT_TINT, M_GLASS_ALPHA, M_GLASS_ETA, M_GLASS_MS,
                          M_GLASS_TINT, M_LAMBERTIAN, M_METAL_ALPHA, M_METAL_F0, M_METAL_F90, M_METAL_MS, M_SHEEN,
                          M_SHEEN_LAYER, M_SHEEN_ROUGHNESS, M_SPEC_ALPHA, M_SPEC_ETA, M_SPEC_MS, M_SPEC_TINT,
                          M_TRANSPARENT, N, NC, ND, P, S, SHEEN, SHEEN_A, SHEEN_B, SHEEN_W, SMOOTH, SPEC, SPECULAR,
                          SPEC_ALPHA, SPEC_ETA, SPEC_SCALE, T, TRANSPARENT, TRANSPARENT_W, WO, coat_split,
                          diffuse_only, get3, is_active, luminance, put3, row3, to_local)
from .bsdf_tables import dielectric_albedo, fresnel_avg, glass_albedo, multiscatter_scale, sheen_lookup
from .jit import kernel, step
from .vec3 import add, length, max3, mul, scale, sub


@kernel
def valid_reflection_normal(ns, ng, wo):
    """ns, or where the mirror direction R = 2 (wo.ns) ns - wo dips below min(0.9 wo.ng, 0.01) over the facet,
    the half vector of wo and R pulled up to that height (principled.valid_reflection_normal)."""
    R = sub(scale(ns, 2.0 * ndot(wo, ns)), wo)
    height = ndot(R, ng)
    threshold = min(0.9 * ndot(wo, ng), 0.01)
    if not height < threshold:
        return ns
    tangent = sub(R, scale(ng, height))
    t_len = length(tangent)
    if t_len > 1e-12:
        d = max(t_len, 1e-300)
        tangent = (tangent[0] / d, tangent[1] / d, tangent[2] / d)
    else:
        tangent = (0.0, 0.0, 0.0)
    n_new = add(wo, add(scale(tangent, math.sqrt(max(1.0 - threshold * threshold, 0.0))), scale(ng, threshold)))
    n_len = length(n_new)
    if n_len > 1e-12:
        d = max(n_len, 1e-300)
        return (n_new[0] / d, n_new[1] / d, n_new[2] / d)
    return ng


@kernel
def below_layer(layer_albedo):
    """What a layer leaves to the lobes below: 1 - min(max_c A, 1)."""
    return 1.0 - min(max3(layer_albedo), 1.0)


@kernel
def energy_scale(cos_o, alpha, multiscatter, f_avg):
    """Multiscatter GGX scale s(cos θo) (3-tuple) of a rough lobe that asks for it, else exactly 1."""
    if multiscatter > 0.0 and not alpha < ALPHA_DELTA:
        return multiscatter_scale(cos_o, math.sqrt(alpha), f_avg)
    return (1.0, 1.0, 1.0)


@kernel
def dielectric_layer(cos_o, weight, alpha, eta, multiscatter):
    """(A, s): a dielectric reflection layer's albedo A = weight E_F(cos θo) s and its Multiscatter scale s;
    smooth layers: A = weight F(cos θo), s = 1 (layering.dielectric_layer)."""
    f0 = f0_from_eta(eta if eta >= 1.0 else 1.0 / eta)
    s = (1.0, 1.0, 1.0)
    if multiscatter > 0.0 and not alpha < ALPHA_DELTA:
        fa = fresnel_avg(f0)
        s = multiscatter_scale(cos_o, math.sqrt(alpha), scale(weight, fa))
    if alpha < ALPHA_DELTA:
        E_F = fresnel_dielectric(cos_o, eta)
    else:
        E_F = dielectric_albedo(cos_o, math.sqrt(alpha), f0)
    return mul(scale(weight, E_F), s), s


@kernel
def glass_scale(wo_z, alpha, eta, multiscatter):
    """1 / E_glass(|cos θo|) of rough Multiscatter glass (wo_z in the glass frame), else 1 (layering.glass_scale)."""
    if not (multiscatter > 0.0) or glass_is_delta(alpha, eta):
        return 1.0
    etap = eta if wo_z >= 0.0 else 1.0 / eta
    return 1.0 / max(glass_albedo(abs(wo_z), math.sqrt(alpha), etap), 1e-3)


@kernel
def coat_transmittance(cos_o, coat, tint, eta):
    """mix(1, tint^(1 / cos θt), w) per channel, w = max_c coat, θt refracted inside the coat; 1 for white."""
    w = min(max(max3(coat), 0.0), 1.0)
    etap = eta if eta >= 1.0 else 1.0 / eta
    cos_t = math.sqrt(min(max(1.0 - (1.0 - cos_o * cos_o) / (etap * etap), 1e-4), 1.0))
    if tint[0] >= 1.0 and tint[1] >= 1.0 and tint[2] >= 1.0:
        return (1.0, 1.0, 1.0)
    e = 1.0 / cos_t
    return (1.0 + w * (math.pow(min(max(tint[0], 0.0), 1.0), e) - 1.0),
            1.0 + w * (math.pow(min(max(tint[1], 0.0), 1.0), e) - 1.0),
            1.0 + w * (math.pow(min(max(tint[2], 0.0), 1.0), e) - 1.0))


@kernel
def _scale_below(rec, below, sheen_too):
    """Every lobe under a layer (diffuse, specular, metal, glass; the coat too under the sheen) times ``below``."""
    for k in (DIFFUSE_W, SPEC, METAL_F0, METAL_F90, GLASS_W):
        put3(rec, k, mul(get3(rec, k), below))
    if sheen_too:
        put3(rec, COAT_W, mul(get3(rec, COAT_W), below))


@kernel
def _probabilities(rec, cos_o, spec_albedo, coat_albedo):
    """p_j = L(weight_j) / sum_k L(weight_k) over the kept lobes (all 0: the surface absorbs everything)."""
    w = (luminance(get3(rec, DIFFUSE_W)) if is_active(rec, DIFFUSE) else 0.0,
         luminance(spec_albedo) if is_active(rec, SPECULAR) else 0.0,
         luminance(mul(schlick(get3(rec, METAL_F0), get3(rec, METAL_F90), cos_o), get3(rec, METAL_SCALE)))
         if is_active(rec, METAL) else 0.0,
         luminance(get3(rec, GLASS_W)) if is_active(rec, GLASS) else 0.0,
         luminance(get3(rec, TRANSPARENT_W)) if is_active(rec, TRANSPARENT) else 0.0,
         luminance(coat_albedo) if is_active(rec, COAT) else 0.0,
         luminance(get3(rec, SHEEN_W)) if is_active(rec, SHEEN) else 0.0)
    total = 0.0
    for j in range(7):
        total += w[j]
    for j in range(7):
        rec[P + j] = w[j] / total if total > 0.0 else 0.0


@step
def _frame(params, m, ns, interp, nc, ng, wo, front, smooth_shading, rec):
    """The record's frame and normals (setup_row's first half): s, t, n, flip, the active flags, local wo, the
    diffuse lobe's own normal, the bump shadowing normal and the coat's normal."""
    unbent = ns
    has_nc = nc[0] != 0.0 or nc[1] != 0.0 or nc[2] != 0.0
    if smooth_shading:
        if params[m, M_LAMBERTIAN] != 0.0:
            if not ndot(wo, ns) > 0.0:
                wo = ns
        else:
            ns = valid_reflection_normal(ns, ng, wo)
            if has_nc:
                nc = valid_reflection_normal(nc, ng, wo)
    s, t = orthonormal_basis(ns)
    put3(rec, S, s)
    put3(rec, T, t)
    put3(rec, N, ns)
    rec[FLIP] = 1.0 if front else -1.0
    for j in range(7):
        rec[ACTIVE + j] = params[m, M_ACTIVE + j]
    put3(rec, WO, to_local(rec, wo))
    nd = (0.0, 0.0, 1.0)
    if rec[ACTIVE + DIFFUSE] != 0.0 and (unbent[0] != ns[0] or unbent[1] != ns[1] or unbent[2] != ns[2]):
        nd = to_local(rec, unbent)
    put3(rec, ND, nd)
    put3(rec, SMOOTH, (0.0, 0.0, 0.0))
    rec[BUMP_CORRECTION] = 0.0
    put3(rec, NC, (0.0, 0.0, 1.0))
    if has_nc and rec[ACTIVE + COAT] != 0.0 and (nc[0] != ns[0] or nc[1] != ns[1] or nc[2] != ns[2]):
        put3(rec, NC, to_local(rec, nc))
    if rec[ACTIVE + DIFFUSE] != 0.0 and (interp[0] != unbent[0] or interp[1] != unbent[1] or interp[2] != unbent[2]):
        put3(rec, SMOOTH, to_local(rec, interp))
        rec[BUMP_CORRECTION] = params[m, M_BUMP_CORRECTION]


@kernel
def setup(mt, m, ns, ng, wo, front, smooth_shading, rec):
    """Fill ``rec`` (REC_SIZE float64) with one row of shading.prepare_bsdf for material row m (int), world ns, ng
    (on wo's side), wo, ``front`` (wo on the winding's side), ``smooth_shading`` (the mesh has corner normals).
    A Lambertian row (its only weight the diffuse one) takes ``_setup_lambertian``."""
    params = mt.params
    if params[m, M_LAMBERTIAN] != 0.0:
        _setup_lambertian(params, m, ns, ng, wo, front, smooth_shading, rec)
    else:
        setup_row(params, m, ns, ns, NO_NORMAL, ng, wo, front, smooth_shading, rec)


@kernel
def _setup_lambertian(params, m, ns, ng, wo, front, smooth_shading, rec):
    """setup_row for a Lambertian material row (shading.lambertian_materials: every lobe weight but the diffuse one
    is 0), without the layers: what they leave there is the diffuse weight unscaled (each layer above it has
    albedo 0), p_D = w / w and every other p_j 0. The other lobes keep their row's parameters with weight 0 and
    energy scales 1 (the layers' scales multiply only those zero weights, so sample, evaluate and lobe_colors give
    the general path's bits: tests/core/test_kernels_bsdf.py)."""
    _frame(params, m, ns, ns, NO_NORMAL, ng, wo, front, smooth_shading, rec)
    for k in range(DIFFUSE_W, ND):
        rec[k] = 0.0
    _copy_parameters(params, m, rec)
    _diffuse_alone(rec)


@step
def _diffuse_alone(rec):
    """The lobe probabilities where the diffuse lobe is the only one with weight: what _probabilities gives then,
    p_D = w / (0 + w) (1, or NaN for an infinite weight; 0 for none or an inactive lobe) and every other p_j 0 (the
    record's P zeroed before)."""
    w = luminance(get3(rec, DIFFUSE_W)) if is_active(rec, DIFFUSE) else 0.0
    total = 0.0 + w
    rec[P + DIFFUSE] = w / total if total > 0.0 else 0.0


@step
def _copy_parameters(params, m, rec):
    """The row's lobe weights and parameters into a zeroed record, the energy scales 1 (setup_row's gather)."""
    put3(rec, DIFFUSE_W, row3(params, m, M_ALBEDO))
    for j in (SPEC_SCALE, METAL_SCALE, COAT_SCALE):
        put3(rec, j, (1.0, 1.0, 1.0))
    rec[GLASS_SCALE] = 1.0
    rec[SHEEN_A] = 1.0
    if is_active(rec, SPECULAR):
        put3(rec, SPEC, row3(params, m, M_SPEC_TINT))
        rec[SPEC_ALPHA], rec[SPEC_ETA] = params[m, M_SPEC_ALPHA], params[m, M_SPEC_ETA]
    if is_active(rec, METAL):
        put3(rec, METAL_F0, row3(params, m, M_METAL_F0))
        put3(rec, METAL_F90, row3(params, m, M_METAL_F90))
        rec[METAL_ALPHA] = params[m, M_METAL_ALPHA]
    if is_active(rec, GLASS):
        put3(rec, GLASS_W, row3(params, m, M_GLASS_TINT))
        rec[GLASS_ALPHA], rec[GLASS_ETA] = params[m, M_GLASS_ALPHA], params[m, M_GLASS_ETA]
    if is_active(rec, TRANSPARENT):
        put3(rec, TRANSPARENT_W, row3(params, m, M_TRANSPARENT))
    if is_active(rec, COAT):
        put3(rec, COAT_W, row3(params, m, M_COAT))
        rec[COAT_ALPHA], rec[COAT_ETA] = params[m, M_COAT_ALPHA], params[m, M_COAT_ETA]


NO_NORMAL = (0.0, 0.0, 0.0)     # setup_row's ``nc`` when the coat has no normal of its own


@kernel
def setup_row(params, m, ns, interp, nc, ng, wo, front, smooth_shading, rec):
    """``setup`` from row m of ``params`` (MaterialTable.params, or a shader program's per-hit rows of the same
    columns, kernels/programs.py). ``interp`` is the interpolated normal before a normal map: where the map moved
    ns off it, the diffuse lobe gets the bump shadowing term (principled.prepare's ``smooth``); a mapped normal is
    shaded as a smooth one (``smooth_shading`` True, shading.prepare_bsdf). ``nc`` is the coat lobe's own normal
    (Coat Normal; NO_NORMAL: none), made valid for reflection as ns is; the coat's layer is then seen at wo's
    cosine about it."""
    _frame(params, m, ns, interp, nc, ng, wo, front, smooth_shading, rec)
    # the material row's lobe weights and parameters; pruned lobes stay 0 (gather and layers are in line here: a
    # call that receives arrays counts a reference on each, kernels/jit.py)
    for k in range(DIFFUSE_W, ND):
        rec[k] = 0.0
    _copy_parameters(params, m, rec)
    if diffuse_only(rec):            # the scene keeps the diffuse lobe alone: no layers above it
        _diffuse_alone(rec)
        return
    # the layers: sheen, specular, metal, glass and coat energies seen from wo, then the lobe probabilities p_j
    cos_o = min(max(rec[WO + 2], 0.0), 1.0)
    cos_coat = min(max(ndot(get3(rec, WO), get3(rec, NC)), 0.0), 1.0) if coat_split(rec) else cos_o
    spec_albedo = coat_albedo = (0.0, 0.0, 0.0)
    sheen_below = 1.0
    if is_active(rec, SHEEN):
        a, b, A = sheen_lookup(cos_o, params[m, M_SHEEN_ROUGHNESS])
        rec[SHEEN_A], rec[SHEEN_B] = a, b
        put3(rec, SHEEN_W, scale(row3(params, m, M_SHEEN), A))
        sheen_below = below_layer(scale(get3(rec, SHEEN_W), params[m, M_SHEEN_LAYER]))
    if is_active(rec, SPECULAR):
        spec_albedo, ms = dielectric_layer(cos_o, get3(rec, SPEC), rec[SPEC_ALPHA], rec[SPEC_ETA],
                                           params[m, M_SPEC_MS])
        put3(rec, SPEC_SCALE, ms)
        put3(rec, DIFFUSE_W, scale(get3(rec, DIFFUSE_W), below_layer(spec_albedo)))
    if is_active(rec, METAL):
        f0, f90 = get3(rec, METAL_F0), get3(rec, METAL_F90)
        f_avg = (f0[0] + (f90[0] - f0[0]) / 21.0, f0[1] + (f90[1] - f0[1]) / 21.0, f0[2] + (f90[2] - f0[2]) / 21.0)
        put3(rec, METAL_SCALE, energy_scale(cos_o, rec[METAL_ALPHA], params[m, M_METAL_MS], f_avg))
    if is_active(rec, GLASS):
        g = glass_scale(rec[WO + 2] * rec[FLIP], rec[GLASS_ALPHA], rec[GLASS_ETA], params[m, M_GLASS_MS])
        rec[GLASS_SCALE] = g
        put3(rec, GLASS_W, scale(get3(rec, GLASS_W), g))
    if is_active(rec, COAT):
        coat = get3(rec, COAT_W)
        coat_albedo, ms = dielectric_layer(cos_coat, coat, rec[COAT_ALPHA], rec[COAT_ETA], params[m, M_COAT_MS])
        put3(rec, COAT_SCALE, ms)
        ct = row3(params, m, M_COAT_TINT)
        tint = (ct[0] / coat[0] if coat[0] > 0.0 else 1.0, ct[1] / coat[1] if coat[1] > 0.0 else 1.0,
                ct[2] / coat[2] if coat[2] > 0.0 else 1.0)
        below = scale(coat_transmittance(cos_coat, coat, tint, rec[COAT_ETA]), below_layer(coat_albedo))
        _scale_below(rec, below, False)
        spec_albedo = mul(spec_albedo, below)
    if is_active(rec, SHEEN):
        keep = (sheen_below, sheen_below, sheen_below)
        _scale_below(rec, keep, True)
        spec_albedo, coat_albedo = mul(spec_albedo, keep), mul(coat_albedo, keep)
    _probabilities(rec, cos_o, spec_albedo, coat_albedo)
