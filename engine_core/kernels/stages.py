"""The path estimator's stages between two Embree queries, compiled: one loop over a wave's live paths each.

The same estimator as integrators/path.py, vertex by vertex (its docstring states the seed's equation and the names):

    shade      after the closest-hit query: light the rays crossed and the world they escaped to (the BSDF
               strategy, MIS-weighted), the hit's emission (MIS-weighted), the BSDF at the hit, next-event
               estimation's light points and shadow rays (pending their visibility), omega_{i+1} from the BSDF,
               beta *= f |cos| / p, Russian roulette; the surviving paths are written compacted, with their next rays
    shadows    after the occlusion query: the light strategy's estimate f |cos| Li V w / p of each vertex, added
               to its path's radiance under Neumann term depth + 1 (a textured emitter's Li applied to the pending
               contribution in between, by the wave loop: kernels/path.py)

Each path carries its own depth (path regeneration mixes depths in one wave), so the sample dimensions and the
bounce limit are per row. Contributions are added to L in the NumPy core's order (crossed lights, world, suns,
emission, then next-event estimation), so the two backends sum the same terms in the same order.
"""
import math

import numpy as np

from . import bsdf, embree, lights, vec3
from . import geometry as kg
from . import sampler as ks
from .jit import kernel, step

# the integrator's sample-dimension layout (integrators/path.py)
from ..nodes.context import (RAY_DIFFUSE, RAY_GLOSSY, RAY_REFLECT, RAY_SINGULAR, RAY_TRANSMIT,
                             RAY_TRANSPARENT)
from ..integrators.path import DIM_BOUNCE, DIMS_PER_BOUNCE, DIM_LIGHT_SELECT, DIM_LIGHT_POINT, DIM_SPLIT_BASE

_FAR = 3.0e38
DIFFUSE_LOBE, TRANSPARENT, SHEEN_LOBE = 0, 4, 6     # principled.DIFFUSE, TRANSPARENT, SHEEN


@step
def power_heuristic(pdf_a, pdf_b):
    """Veach's power heuristic (beta = 2); 0 where both pdfs are 0 (path.power_heuristic)."""
    a2, b2 = pdf_a * pdf_a, pdf_b * pdf_b
    total = a2 + b2
    return a2 / total if total > 0.0 else 0.0


@step
def bsdf_weight(cfg, pdf_prev, delta_prev, pdf_light):
    """path._MIS.bsdf_weight: emission the BSDF strategy found, against n_light light samples."""
    if cfg.strategy_light:
        return 1.0 if (delta_prev or not pdf_light > 0.0) else 0.0
    if delta_prev:
        return 1.0
    return power_heuristic(pdf_prev, cfg.n_light * pdf_light)


@step
def light_weight(cfg, pdf_light, pdf_bsdf, is_delta):
    """path._MIS.light_weight: one of n_light light samples against the BSDF sample; delta lights weigh 1."""
    if cfg.strategy_light or is_delta:
        return 1.0
    return power_heuristic(cfg.n_light * pdf_light, pdf_bsdf)


@step
def add(out, row, value, term, cfg):
    """L[row] += value under Neumann term ``term``, clamped as Cycles clamps (path._Wave.add)."""
    limit = 0.0 if term == 0 else (cfg.clamp_direct if term == 1 else cfg.clamp_indirect)
    if limit > 0.0:
        peak = max(value[0], max(value[1], value[2]))
        value = vec3.scale(value, min(1.0, limit / max(peak, 1e-300)))
    out.L[row, 0] += value[0]
    out.L[row, 1] += value[1]
    out.L[row, 2] += value[2]
    k = out.terms.shape[1]
    if k > 0:
        j = min(term, k - 1)
        out.terms[row, j, 0] += value[0]
        out.terms[row, j, 1] += value[1]
        out.terms[row, j, 2] += value[2]


@step
def consistent_side(wi, ng, ns):
    """path.consistent_side: wi strictly on one side of both the geometric and the shading normal."""
    a = vec3.dot(wi, ng)
    return a * vec3.dot(wi, ns) > 0.0


@step
def _escaped(cfg, la, out, cur, i, row, depth, d):
    """The world and the suns a ray that left the scene sees (path._gather_escaped)."""
    beta = vec3.row(cur.beta, i)
    mis = cfg.n_light > 0
    Le, pdf = lights.world_escaped(la, d)
    if mis:
        Le = vec3.scale(Le, bsdf_weight(cfg, cur.pdf_prev[i], cur.delta_prev[i], pdf))
    transparent_film = depth == 0 and cfg.transparent
    if depth == 0 and out.environment.shape[0] > 0:
        vec3.store(out.environment, row, Le)
    if not transparent_film:
        add(out, row, vec3.mul(beta, Le), depth, cfg)
    if transparent_film:
        out.alpha[row] = 0.0
    for k in range(lights.n_suns(la)):
        Le, pdf = lights.sun_escaped(la, k, d)
        if mis:
            Le = vec3.scale(Le, bsdf_weight(cfg, cur.pdf_prev[i], cur.delta_prev[i], pdf))
        add(out, row, vec3.mul(beta, Le), depth, cfg)


@step
def _crossed(cfg, la, out, cur, i, row, depth, o, d, t_surface):
    """The Blender light the ray crosses first before its hit (path._gather_light_hits)."""
    k, Le = lights.first_crossed(la, o, d, t_surface, depth == 0)
    if k < 0:
        return
    if cfg.n_light > 0 and depth > 0:
        origin = vec3.sub(o, vec3.scale(d, cur.mis_t[i]))            # the last vertex that scattered
        pdf = lights.light_crossed_pdf(la, k, origin, d)
        Le = vec3.scale(Le, bsdf_weight(cfg, cur.pdf_prev[i], cur.delta_prev[i], pdf))
    add(out, row, vec3.mul(vec3.row(cur.beta, i), Le), depth, cfg)
    if depth == 0 and out.emission_aov.shape[0] > 0:
        for c in range(3):
            out.emission_aov[row, c] += Le[c]


@step
def _emission(cfg, la, out, cur, i, row, depth, Le, prim, t, ng, wo, b1, b2):
    """Emission Le the BSDF strategy found on the hit surface (path._gather_emission)."""
    if cfg.n_light > 0 and cfg.has_emitters:
        dist = np.float64(t) + cur.mis_t[i]
        pdf = lights.emitter_pdf(la, prim, dist * dist, ng, wo, b1, b2)
        Le = vec3.scale(Le, bsdf_weight(cfg, cur.pdf_prev[i], cur.delta_prev[i], pdf))
    add(out, row, vec3.mul(vec3.row(cur.beta, i), Le), depth, cfg)


# first-hit passes in out.first, columns per name (passes.AOV_CHANNELS; -1: not requested): Position, Depth, Normal,
# Denoising Normal, Object Index, Material Index, UV, Diffuse / Glossy / Transmission Color, Denoising Albedo
FIRST_HIT = ("Position", "Depth", "Normal", "Denoising Normal", "Object Index", "Material Index", "UV",
             "Diffuse Color", "Glossy Color", "Transmission Color", "Denoising Albedo")


@step
def _put(first, row, col, value):
    if col >= 0:
        for c in range(len(value)):
            first[row, col + c] = value[c]


@step
def _record_first_hit(cfg, out, rec, row, m, pass_index, object_index, uvs, uv_row, p, b1, b2, Le):
    """The camera ray's own surface: data passes, emission seen directly, lobe colours (path._record_first_hit).
    object_index: the surface's object pass index (-1: the scene has none); uvs[uv_row] its triangle's UVs (uvs
    of one row: the scene has none)."""
    col = out.first_cols
    first = out.first
    _put(first, row, col[0], vec3.add(p, cfg.origin))
    _put(first, row, col[1], (vec3.dot(vec3.sub(p, cfg.eye), cfg.forward),))
    n = bsdf.shading_normal(rec)
    _put(first, row, col[2], n)
    _put(first, row, col[3], n)
    if col[4] >= 0 and object_index >= 0.0:
        _put(first, row, col[4], (object_index,))
    _put(first, row, col[5], (pass_index[m],))
    if col[6] >= 0:                                   # (0, 0, 1) on meshes without a UV map
        st = (0.0, 0.0)
        if uvs.shape[0] > 1:
            u, v = np.float64(b1), np.float64(b2)
            w = 1.0 - u - v
            uv = uvs[uv_row]
            st = (w * uv[0, 0] + u * uv[1, 0] + v * uv[2, 0], w * uv[0, 1] + u * uv[1, 1] + v * uv[2, 1])
        _put(first, row, col[6], (st[0], st[1], 1.0))
    if col[7] >= 0 or col[8] >= 0 or col[9] >= 0 or col[10] >= 0:
        diffuse, glossy, transmission = bsdf.lobe_colors(rec)
        _put(first, row, col[7], diffuse)
        _put(first, row, col[8], glossy)
        _put(first, row, col[9], transmission)
        a = vec3.add(vec3.add(diffuse, glossy), transmission)
        _put(first, row, col[10], (min(max(a[0], 0.0), 1.0), min(max(a[1], 0.0), 1.0), min(max(a[2], 0.0), 1.0)))
    if out.emission_aov.shape[0] > 0:
        for c in range(3):
            out.emission_aov[row, c] += Le[c]


@step
def _light_numbers(cfg, samples, i, keys, dim, j):
    """(u_select, u0, u1) of light sample j at vertex i: the bounce's own (ks.bounce_samples) for j = 0, the
    split dimensions past every path's own (path.direct_light) drawn here for the others."""
    if j == 0:
        return samples[ks.U_LIGHT_SELECT, i], samples[ks.U_LIGHT_0, i], samples[ks.U_LIGHT_1, i]
    pk, idx, path_key = keys
    base = _light_base(dim, j)
    u0, u1 = ks.get2d(pk, idx, path_key, cfg.stratified_dims, base + DIM_LIGHT_POINT)
    return ks.get1d(pk, idx, path_key, cfg.stratified_dims, base + DIM_LIGHT_SELECT), u0, u1


@step
def _light_sample(cfg, mt, la, rec, u_select, u0, u1, p, offset, ng, n, side):
    """One of next-event estimation's light samples at a vertex (path._one_light_sample before its visibility),
    from its numbers u_select, (u0, u1): (valid, shadow-ray origin, direction (float32 3-tuples), t_max, casts a
    shadow, f |cos| Li w / pdf, emitter, wi). On a textured emitter (emitter = (primitive, b1, b2), lights.sample)
    Li is 1 here: the estimate waits for the program's Le at that point, seen from -wi (kernels/path.py)."""
    wi, dist, target, Li, pdf, is_delta, source, emitter = lights.sample(la, p, u_select, u0, u1)
    o = kg.spawn_origin(p, offset, ng, wi)
    if not (consistent_side(wi, ng, side) and pdf > 0.0 and vec3.max3(Li) > 0.0):
        return False, o, o, np.float32(0.0), False, (0.0, 0.0, 0.0), emitter, wi
    f, pdf_bsdf = bsdf.evaluate(mt, rec, wi)
    cos_x = abs(vec3.dot(n, wi))
    w = light_weight(cfg, pdf, pdf_bsdf, is_delta)
    if math.isfinite(target[0]):              # an emissive triangle: the segment to its offset point
        seg = vec3.sub(target, (np.float64(o[0]), np.float64(o[1]), np.float64(o[2])))
        seg_len = vec3.length(seg)
        d = (seg[0] / seg_len, seg[1] / seg_len, seg[2] / seg_len) if seg_len > 0.0 else seg
        t_max = min(seg_len, _FAR)
    else:
        d = wi
        t_max = min(dist * (1.0 - 1e-6), _FAR)
    d32 = (np.float32(d[0]), np.float32(d[1]), np.float32(d[2]))
    return (True, o, d32, np.float32(t_max), lights.casts_shadow(la, source),
            vec3.mul(vec3.scale(f, cos_x * w / pdf), Li), emitter, wi)


@step
def _light_base(dim, j):
    """The first sample dimension of light sample j at a vertex whose own dimensions start at ``dim``."""
    return dim if j == 0 else DIM_SPLIT_BASE + DIMS_PER_BOUNCE * (dim * 64 + j)


@step
def _next_event(cfg, mt, la, rec, i, keys, dim, samples, p, offset, ng, shadow, n_shadow):
    """Next-event estimation's light samples at vertex i (path.direct_light): each valid one becomes a shadow ray
    with its pending contribution f |cos| Li w / pdf (on a textured emitter f |cos| w / pdf, and the point in
    shadow.emitter_prim / emitter_at for the wave loop to apply Li); returns the new shadow-ray count."""
    n = bsdf.shading_normal(rec)
    side = bsdf.side_normal(rec)
    for j in range(cfg.n_light):
        u_select, u0, u1 = _light_numbers(cfg, samples, i, keys, dim, j)
        valid, o, d, t_max, casts, contrib, emitter, wi = _light_sample(cfg, mt, la, rec, u_select, u0, u1, p,
                                                                        offset, ng, n, side)
        if not valid:
            continue
        k = n_shadow
        shadow.emitter_prim[k] = emitter[0]
        if emitter[0] >= 0:
            shadow.emitter_at[k, 0], shadow.emitter_at[k, 1] = emitter[1], emitter[2]
            shadow.emitter_at[k, 2], shadow.emitter_at[k, 3], shadow.emitter_at[k, 4] = wi
        shadow.vertex[k] = i
        shadow.casts[k] = casts
        shadow.o[k, 0], shadow.o[k, 1], shadow.o[k, 2] = o
        shadow.d[k, 0], shadow.d[k, 1], shadow.d[k, 2] = d
        shadow.t_max[k] = t_max
        vec3.store(shadow.contrib, k, contrib)
        n_shadow += 1
    return n_shadow


@step
def _next_event_traced(cfg, mt, la, rec, cur, i, keys, dim, samples, p, offset, ng, scene, f32, u32, address,
                       out):
    """_next_event with each shadow ray traced at once (embree.occluded) and the estimate beta (1/M) sum_j
    f |cos| Li V w / p added under term depth + 1, as ``shadows`` adds it; returns the shadow rays traced. Not for
    scenes with textured emitters, whose Li only NumPy evaluates (kernels/path.trace takes the array route)."""
    n = bsdf.shading_normal(rec)
    side = bsdf.side_normal(rec)
    total = (0.0, 0.0, 0.0)
    traced = 0
    for j in range(cfg.n_light):
        u_select, u0, u1 = _light_numbers(cfg, samples, i, keys, dim, j)
        valid, o, d, t_max, casts, contrib, _, _ = _light_sample(cfg, mt, la, rec, u_select, u0, u1, p, offset, ng,
                                                                 n, side)
        if not valid:
            continue
        traced += 1
        if not (casts and embree.occluded(scene, f32, u32, address, o, d, t_max)):
            total = vec3.add(total, contrib)
    if traced:
        m = np.float64(cfg.n_light)
        direct = (total[0] / m, total[1] / m, total[2] / m)
        add(out, cur.row[i], vec3.mul(vec3.row(cur.beta, i), direct), cur.depth[i] + 1, cfg)
    return traced


_ZERO = (0.0, 0.0, 0.0)


@step
def _ray_of(cur, i):
    """The ray path i just traced, in float64 (the NaN firewall tests it before anything else)."""
    o = (np.float64(cur.o[i, 0]), np.float64(cur.o[i, 1]), np.float64(cur.o[i, 2]))
    d = (np.float64(cur.d[i, 0]), np.float64(cur.d[i, 1]), np.float64(cur.d[i, 2]))
    return o, d


@step
def _vertex(cfg, geo, mt, la, hv, cur, i, o, d, prim, copy, t, u, v, out, rec):
    """Path i's vertex up to next-event estimation (the NumPy core's stages 'escaped' to 'surface' and the BSDF):
    the lights crossed, the world escaped to, the hit's emission, the BSDF record in ``rec``, the first-hit passes.
    ``copy``: the placed copy hit (accel's Instanced; prim is then its prototype's triangle), or -1.
    Returns (shaded, p, offset, ng, dim, keys): shaded False where the path ends here."""
    row = cur.row[i]
    depth = cur.depth[i]
    keys = (cur.pixel_key[i], cur.index[i], cur.path_key[i])
    if cfg.hittable:
        _crossed(cfg, la, out, cur, i, row, depth, o, d, np.float64(t) if prim >= 0 else np.inf)
    if prim < 0:
        _escaped(cfg, la, out, cur, i, row, depth, d)
        return False, _ZERO, _ZERO, _ZERO, 0, keys
    wo = vec3.neg(d)
    if copy >= 0:                                 # a placed copy: its prototype's triangle, moved
        proto = geo.copy_proto[copy]
        r = geo.proto_base[proto] + prim
        p, p_error, ng, ns, front = kg.instance_surface(geo.proto_vertices, geo.proto_normals,
                                                        geo.proto_corner_normals, geo.proto_smooth, r,
                                                        geo.copy_xf, copy, u, v, wo)
        m = geo.proto_material[r]
        smooth = geo.proto_smooth
        object_index, uvs, uv_row = geo.proto_object_index[proto], geo.proto_uvs, r
    else:
        p, p_error, ng, ns, front = kg.surface(geo.vertices, geo.normals, geo.corner_normals, geo.smooth, prim, u,
                                               v, wo)
        tri = geo.tri_idx[prim]
        m = geo.material_idx[tri]
        smooth = geo.smooth
        object_index = geo.object_index[tri] if geo.object_index.shape[0] > 0 else -1.0
        uvs, uv_row = geo.uvs, tri
    k = hv.slot[i] if hv.active else -1           # the hit's row of shader-program values, or -1
    Le = vec3.row(hv.emission, k) if k >= 0 and hv.has_emission else vec3.row(geo.emission, m)
    if geo.emissive[m] and copy < 0:              # (prototypes are never emissive: render.prepare writes them out)
        _emission(cfg, la, out, cur, i, row, depth, Le, prim, t, ng, wo, u, v)
    if depth == cfg.max_bounces + 1 or (cfg.whitted and cur.final[i]):
        return False, p, p, ng, 0, keys
    if k < 0:
        bsdf.setup(mt, m, ns, ng, wo, front, smooth, rec)
    else:
        nc = vec3.row(hv.coat_normal, k) if hv.has_coat_normal else (0.0, 0.0, 0.0)
        if hv.has_normal:                                 # a normal map: shaded as smooth, bump shadowing
            bsdf.setup_row(hv.params, k, vec3.row(hv.normal, k), ns, nc, ng, wo, front, True, rec)
        else:
            bsdf.setup_row(hv.params, k, ns, ns, nc, ng, wo, front, smooth, rec)
    if depth == 0 and out.first_hit:
        _record_first_hit(cfg, out, rec, row, m, geo.pass_index, object_index, uvs, uv_row, p, u, v, Le)
    return True, p, kg.spawn_offset(p, p_error, ng), ng, DIM_BOUNCE + DIMS_PER_BOUNCE * depth, keys


@kernel
def shade(cfg, geo, mt, la, cur, n_live, hit_prim, hit_t, hit_u, hit_v, hv, out, nxt, shadow, rec, samples):
    """One bounce of every live path (the NumPy core's stages from 'escaped' to 'scatter'); returns
    (paths alive, shadow rays). ``cur`` holds the live paths and the rays just traced (hit_*: Embree's answers),
    ``hv`` the shader programs' values at the textured hits (programs.HitValues), ``nxt`` receives the survivors
    compacted with their next rays, ``shadow`` the shadow rays of each vertex, in vertex order; ``samples``
    (ks.N_BOUNCE_SAMPLES, >= n_live) float64 scratch for the bounce's numbers (ks.bounce_samples)."""
    _draw(cfg, cur, n_live, samples)
    n_next = 0
    n_shadow = 0
    for i in range(n_live):
        o, d = _ray_of(cur, i)
        if not (kg.is_finite3(o) and kg.is_finite3(d)):       # the NaN firewall on rays
            out.L[cur.row[i], 0] = np.nan
            continue
        shaded, p, offset, ng, dim, keys = _vertex(cfg, geo, mt, la, hv, cur, i, o, d, hit_prim[i], -1, hit_t[i],
                                                   hit_u[i], hit_v[i], out, rec)
        if not shaded:
            continue
        if cfg.use_nee and bsdf.has_rough(rec):
            n_shadow = _next_event(cfg, mt, la, rec, i, keys, dim, samples, p, offset, ng, shadow, n_shadow)
        if _scatter(cfg, mt, rec, cur, i, nxt, n_next, samples, cur.depth[i], p, offset, ng, hit_t[i], out,
                    cur.row[i]):
            n_next += 1
    return n_next, n_shadow


@kernel
def bounce(cfg, geo, mt, la, cur, n_live, hv, scene, f32, u32, address, out, nxt, rec, samples):
    """``shade`` with the rays traced here, one at a time (kernels/embree.py): the closest hit of each live path,
    then its vertex, its shadow rays traced and their estimates added at once, its next ray; the whole bounce
    without Python or the GIL. Returns (paths alive, closest-hit rays traced, shadow rays traced)."""
    _draw(cfg, cur, n_live, samples)
    n_next = 0
    n_hit = 0
    n_shadow = 0
    for i in range(n_live):
        o, d = _ray_of(cur, i)
        if not (kg.is_finite3(o) and kg.is_finite3(d)):       # the NaN firewall on rays: never traced
            out.L[cur.row[i], 0] = np.nan
            continue
        prim, t, u, v = embree.intersect(scene, f32, u32, address, (cur.o[i, 0], cur.o[i, 1], cur.o[i, 2]),
                                         (cur.d[i, 0], cur.d[i, 1], cur.d[i, 2]), cur.t_max[i])
        n_hit += 1
        copy = embree.copy_of(u32) if geo.placed else -1
        shaded, p, offset, ng, dim, keys = _vertex(cfg, geo, mt, la, hv, cur, i, o, d, prim, copy, t, u, v, out,
                                                   rec)
        if not shaded:
            continue
        if cfg.use_nee and bsdf.has_rough(rec):
            n_shadow += _next_event_traced(cfg, mt, la, rec, cur, i, keys, dim, samples, p, offset, ng, scene, f32,
                                           u32, address, out)
        if _scatter(cfg, mt, rec, cur, i, nxt, n_next, samples, cur.depth[i], p, offset, ng, t, out, cur.row[i]):
            n_next += 1
    return n_next, n_hit, n_shadow


@step
def _draw(cfg, cur, n_live, samples):
    """The bounce's numbers for every live path at once (ks.bounce_samples: light, lobe, BSDF, roulette)."""
    ks.bounce_samples(cur.pixel_key, cur.index, cur.path_key, cur.depth, n_live, cfg.stratified_dims, DIM_BOUNCE,
                      DIMS_PER_BOUNCE, samples)


@step
def _scatter(cfg, mt, rec, cur, i, nxt, j, samples, depth, p, offset, ng, t_hit, out, row):
    """Sample omega_{i+1}, beta *= f |cos| / pdf, roulette; writes a survivor to nxt[j] (path._scatter)."""
    u_lobe = samples[ks.U_LOBE, i] if cfg.lobe_choice else 0.0
    u0, u1 = samples[ks.U_BSDF_0, i], samples[ks.U_BSDF_1, i]
    wi, weight, pdf, is_delta, lobe = bsdf.sample(mt, rec, u_lobe, u0, u1)
    beta = vec3.mul(vec3.row(cur.beta, i), weight)
    if not kg.is_finite3(beta):                   # a non-finite BSDF sample poisons its camera sample
        out.L[row, 0] = np.nan
        beta = (0.0, 0.0, 0.0)
    eta_scale = cur.eta_scale[i] * bsdf.eta_scale(rec, wi)
    mis_t = 0.0
    if lobe == TRANSPARENT:                       # a transparent crossing is not a scattering for MIS
        mis_t = cur.mis_t[i] + np.float64(t_hit)
        pdf, is_delta = cur.pdf_prev[i], cur.delta_prev[i]
    alive = vec3.max3(beta) > 0.0 and consistent_side(wi, ng, bsdf.side_normal(rec))
    if depth + 1 >= cfg.rr_depth:                 # Russian roulette: survive with q, beta / q
        u_rr = samples[ks.U_RR, i]
        q = min(math.sqrt(max(vec3.max3(beta) * eta_scale, 0.0)), 1.0)
        if u_rr < q:
            beta = (beta[0] / q, beta[1] / q, beta[2] / q)
        else:
            alive = False
    if not alive:
        return False
    nxt.row[j] = row
    nxt.depth[j] = depth + 1
    vec3.store(nxt.beta, j, beta)
    nxt.pdf_prev[j] = pdf
    nxt.delta_prev[j] = is_delta
    nxt.final[j] = cur.final[i] or not is_delta
    nxt.mis_t[j] = mis_t
    nxt.eta_scale[j] = eta_scale
    nxt.pixel_key[j], nxt.index[j], nxt.path_key[j] = cur.pixel_key[i], cur.index[i], cur.path_key[i]
    nxt.width[j] = cur.width[i] + cur.spread[i] * np.float64(t_hit)     # the ray cone at this vertex (path._surface)
    nxt.spread[j] = cur.spread[i]
    _next_ray_state(cur, i, nxt, j, lobe, is_delta, wi, ng)
    o = kg.spawn_origin(p, offset, ng, wi)
    nxt.o[j, 0], nxt.o[j, 1], nxt.o[j, 2] = o
    nxt.d[j, 0], nxt.d[j, 1], nxt.d[j, 2] = np.float32(wi[0]), np.float32(wi[1]), np.float32(wi[2])
    nxt.t_max[j] = np.float32(_FAR)
    return True


@step
def _next_ray_state(cur, i, nxt, j, lobe, is_delta, wi, ng):
    """The ray state of the ray leaving vertex i (ray_state.scattered): a transparent crossing keeps the flags and
    adds TRANSPARENT; any other scattering sets REFLECT or TRANSMIT by wi's side and DIFFUSE, GLOSSY or
    GLOSSY | SINGULAR, and counts a bounce of its kind."""
    transparent = lobe == TRANSPARENT
    reflect = vec3.dot(wi, ng) > 0.0
    diffuse = lobe == DIFFUSE_LOBE or lobe == SHEEN_LOBE
    if transparent:
        nxt.ray_flags[j] = cur.ray_flags[i] | RAY_TRANSPARENT
    else:
        kind = RAY_DIFFUSE if diffuse else (RAY_GLOSSY | RAY_SINGULAR if is_delta else RAY_GLOSSY)
        nxt.ray_flags[j] = (RAY_REFLECT if reflect else RAY_TRANSMIT) | kind
    scatter = 0 if transparent else 1
    nxt.ray_bounce[j] = cur.ray_bounce[i] + scatter
    nxt.ray_diffuse[j] = cur.ray_diffuse[i] + (1 if scatter and reflect and diffuse else 0)
    nxt.ray_glossy[j] = cur.ray_glossy[i] + (1 if scatter and reflect and not diffuse else 0)
    nxt.ray_transmission[j] = cur.ray_transmission[i] + (1 if scatter and not reflect else 0)
    nxt.ray_transparent[j] = cur.ray_transparent[i] + (0 if scatter else 1)


@kernel
def shadows(cfg, cur, shadow, n_shadow, occluded, transmit, out):
    """Add each vertex's next-event estimate beta (1/M) sum_j f |cos| Li V w / p under term depth + 1
    (path.direct_light). V of a shadow-casting light's ray: 0 where ``occluded``, or, in a scene with transparent
    surfaces, ``transmit`` (n_shadow, 3), the product of the layers' tints (shadows.transmittance; else empty).
    A vertex's rays are consecutive."""
    layered = transmit.shape[0] > 0
    k = 0
    while k < n_shadow:
        i = shadow.vertex[k]
        total = (0.0, 0.0, 0.0)
        while k < n_shadow and shadow.vertex[k] == i:
            if layered:
                contrib = vec3.row(shadow.contrib, k)
                if shadow.casts[k]:
                    contrib = vec3.mul(contrib, vec3.row(transmit, k))
                total = vec3.add(total, contrib)
            elif not (shadow.casts[k] and occluded[k]):
                total = vec3.add(total, vec3.row(shadow.contrib, k))
            k += 1
        n = np.float64(cfg.n_light)
        direct = (total[0] / n, total[1] / n, total[2] / n)
        add(out, cur.row[i], vec3.mul(vec3.row(cur.beta, i), direct), cur.depth[i] + 1, cfg)
