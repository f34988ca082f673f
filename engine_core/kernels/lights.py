"""The light table per row (lights/selection.py): next-event light samples, the light strategy's pdfs for MIS,
escaped and crossed light, as compiled functions over one packed record of arrays (LightArrays).

A vertex draws one source with probability proportional to power from the inclusive CDF over
[mesh group, Blender lights 0..K-1, world]; the solid-angle pdf of a light sample includes that selection
probability (p_mesh, p_lights[k], p_world), so the estimator stays f |cos| Li V / pdf. Per kind:

    lights_mesh.py    emissive triangles: a triangle by power, a point by area (constant emission) or by the
                      tabulated cells of a textured emitter, whose Li the wave loop evaluates in NumPy
    lights_point.py   point and spot (radius, soft falloff, spot blend), and the warps the lights share
    lights_area.py    square, rectangle, disk, ellipse, spread
    lights_sun.py     the sun (angle)
    lights_world.py   the world: constant, or an image with importance sampling and its rotation

``pack_lights(table, accel)`` is plain Python, once per render; every other function here is ``@kernel`` and
takes the LightArrays ``la`` first, points and directions as float64 3-tuples in the accelerator's frame.

Crossed light (the BSDF strategy's rays through Blender lights) follows LightTable.crossed exactly: a ray sees
only the *first* hittable light it crosses before t_surface (the nearest; ties go to point/spot before area and
to the lower index). ``first_crossed`` finds it in one pass; ``light_crossed(la, k, ...)`` answers "is k that
light", so summing it over k = 0..n_hittable-1 gives the same at most one light per ray. k counts the hittable
lights (``hittable_light(la, k)`` is the Blender index); ``light_crossed_pdf`` takes the same k.
"""
from collections import namedtuple

import numpy as np

from ..lights import analytic
from ..lights.light_set import AREA, POINT, SPOT, SUN
from . import lights_area, lights_mesh, lights_point, lights_sun, lights_world
from . import lights_layout as lay
from .jit import kernel, step

GROUP_MESH, GROUP_WORLD = -1, -2       # source codes next to Blender light indices 0..K-1 (selection.py)

# Few arrays (see lights_layout.py): every per-light quantity is a column of ``light``, the world's matrices and
# flags are scalars and tuples.
LightArrays = namedtuple("LightArrays", [
    "cdf",          # (K + 2,) inclusive CDF over [mesh group, Blender lights..., world] (selection.LightTable)
    "light",        # (K, lights_layout.N_COLUMNS) the Blender lights, rebased frame, with their p_lights
    "index",        # (H + S,) int64: the hittable lights (point/spot first, then area), then the suns with an angle
    "n_hittable", "n_suns",             # ints
    "p_mesh", "p_world",                # floats: the mesh group's and the world's selection probabilities
    "mesh",         # MeshArrays
    "world",        # WorldArrays
])
MeshArrays = namedtuple("MeshArrays", [
    "tri",          # (E, 11) per emitter: CDF, accelerator primitive, corners (lights_mesh.CDF, PRIM, CORNERS)
    "prim_data",    # (T', 8) per accelerator primitive: pdf_area, Le, normal, textured row (lights_mesh.PDF_AREA,
                    # LE, NORMAL, CELL_ROW: -1 on constant emitters and non-emitters)
    "cells",        # (E_t, G + 2 G^2) per textured emitter: marginal CDF, conditional CDFs, cell pmf (lights_mesh)
    "grid",         # int G, cells per side of the warp's square (0: no textured emitter)
])
WorldArrays = namedtuple("WorldArrays", [
    "image",        # (H, W, 3) radiance texels (strength applied), row 0 = top; (0, 0, 3) for a constant world
    "cells",        # (H, W, 2): the conditional CDF of each row, the pixel probability
    "row_cdf",      # (H,) the marginal CDF over rows
    "black", "has_image", "has_map",    # bools
    "radiance",     # 3-tuple: the constant radiance
    "map", "map_inv",                   # 9-tuples, row-major: A = map_from_world (identity without one), A^-1
    "det",          # |det A|
])


def _f64(a):
    return np.ascontiguousarray(a, np.float64)


def pack_lights(table, accel):
    """The LightArrays of a selection.LightTable over the accelerator ``accel`` (the PreparedScene's)."""
    lights = table.lights
    hit = analytic.hittable(lights) if len(lights) else np.zeros(0, bool)
    point_like = (lights.kind == POINT) | (lights.kind == SPOT)
    hittable = np.concatenate([np.flatnonzero(hit & point_like), np.flatnonzero(hit & (lights.kind == AREA))])
    suns = np.flatnonzero((lights.kind == SUN) & (lights.sun_half_angle > 0.0))
    return LightArrays(cdf=_f64(table.cdf), light=_light_matrix(lights, table.p_lights),
                       index=np.ascontiguousarray(np.concatenate([hittable, suns]), np.int64),
                       n_hittable=len(hittable), n_suns=len(suns), p_mesh=float(table.p_mesh),
                       p_world=float(table.p_world), mesh=_mesh(table.emitters, accel), world=_world(table.world))


def _light_matrix(lights, p_lights):
    """(K, N_COLUMNS) float64: one row per Blender light in lights_layout's columns."""
    L = np.zeros((len(lights), lay.N_COLUMNS))
    cols = ((lay.KIND, lights.kind), (lay.RADIUS, lights.radius), (lay.SOFT_FALLOFF, lights.soft_falloff),
            (lay.SPOT_COS_HALF, lights.spot_cos_half), (lay.SPOT_SMOOTH, lights.spot_smooth),
            (lay.SUN_HALF_ANGLE, lights.sun_half_angle), (lay.ELLIPSE, lights.is_area_ellipse),
            (lay.SIZE_U, lights.size_u), (lay.SIZE_V, lights.size_v), (lay.AREA, lights.area),
            (lay.SPREAD, lights.spread), (lay.CAST_SHADOW, lights.cast_shadow),
            (lay.VISIBLE_CAMERA, lights.visible_camera), (lay.USE_MIS, lights.use_mis), (lay.P_LIGHT, p_lights))
    for col, values in cols:
        L[:, col] = values
    L[:, lay.POSITION:lay.POSITION + 3] = lights.position
    L[:, lay.FRAME:lay.FRAME + 9] = np.reshape(lights.frame, (-1, 9))
    L[:, lay.LOCAL_FROM_WORLD:lay.LOCAL_FROM_WORLD + 9] = np.reshape(lights.local_from_world, (-1, 9))
    L[:, lay.LE:lay.LE + 3] = lights.Le
    return L


def _mesh(em, accel):
    """MeshArrays of an EmitterTable (constant and textured emitters) over ``accel``."""
    n_em = len(em.prim)
    tri = np.zeros((n_em, 11))
    if n_em:
        tri[:, lights_mesh.CDF], tri[:, lights_mesh.PRIM] = em.cdf, em.prim
        tri[:, lights_mesh.CORNERS:] = np.reshape(em.vertices, (n_em, 9))
    n_prim = len(em.pdf_area)
    data = np.zeros((n_prim, 8))
    data[:, lights_mesh.CELL_ROW] = -1.0
    if n_prim:
        data[:, lights_mesh.PDF_AREA] = em.pdf_area
        if em.radiance is not None and len(em.radiance) == n_prim:
            data[:, lights_mesh.LE:lights_mesh.LE + 3] = em.radiance
        if len(accel.tri_idx) == n_prim:
            data[:, lights_mesh.NORMAL:lights_mesh.NORMAL + 3] = accel.normals
    cells, grid = _cells(getattr(em, "textured", None), data)
    return MeshArrays(tri=tri, prim_data=data, cells=cells, grid=grid)


def _cells(tc, data):
    """(cells (E_t, G + 2 G^2), G) of mesh_emitters.TexturedCells ``tc``, their rows written into ``data``'s
    CELL_ROW column; ((0, 1) zeros, 0) without textured emitters."""
    if tc is None or len(tc.pmf) == 0:
        return np.zeros((0, 1)), 0
    g, n = int(tc.grid), len(tc.pmf)
    data[:, lights_mesh.CELL_ROW] = tc.row_of_prim
    cells = np.concatenate([np.reshape(tc.marginal_cdf, (n, g)), np.reshape(tc.conditional_cdf, (n, g * g)),
                            np.reshape(tc.pmf, (n, g * g))], axis=1)
    return _f64(cells), g


def _world(world):
    """WorldArrays of a world.World."""
    image = world.image is not None
    a = world.map_from_world
    h, w = world.image.shape[:2] if image else (0, 0)
    cells = np.zeros((h, w, 2))
    if image:
        cells[..., 0], cells[..., 1] = world.col_cdf, world.pixel_p
    return WorldArrays(image=_f64(world.image if image else np.zeros((0, 0, 3))), cells=cells,
                       row_cdf=_f64(world.row_cdf if image else np.zeros(0)), black=bool(world.black),
                       has_image=image, has_map=a is not None,
                       radiance=tuple(float(x) for x in np.reshape(world.radiance, 3)),
                       map=_tuple9(np.eye(3) if a is None else a),
                       map_inv=_tuple9(np.eye(3) if a is None else np.linalg.inv(a)),
                       det=1.0 if a is None else abs(float(np.linalg.det(a))))


def _tuple9(m):
    return tuple(float(x) for x in np.reshape(m, 9))


# --- Blender lights by kind (analytic.py) ------------------------------------------------------------------------

@kernel
def _finite3(a):
    return np.isfinite(a[0]) and np.isfinite(a[1]) and np.isfinite(a[2])


@kernel
def sample_li(L, k, p, u0, u1):
    """(wi, dist, Li, pdf per sr, is_delta) toward Blender light k of the light matrix L (analytic.sample_li one
    row): rows whose pdf, Li or wi is not finite, whose pdf is not > 0 or whose dist is NaN get pdf 0, Li 0, wi 0."""
    kind = L[k, lay.KIND]
    if kind == POINT or kind == SPOT:
        wi, dist, Li, pdf, delta = lights_point.sample(L, k, p, u0, u1)
    elif kind == SUN:
        wi, dist, Li, pdf, delta = lights_sun.sample(L, k, u0, u1)
    else:
        wi, dist, Li, pdf, delta = lights_area.sample(L, k, p, u0, u1)
    if not (np.isfinite(pdf) and _finite3(Li) and _finite3(wi) and pdf > 0.0) or np.isnan(dist):
        zero = (0.0, 0.0, 0.0)
        return zero, dist, zero, 0.0, delta
    return wi, dist, Li, pdf, delta


@kernel
def pdf_li(L, k, p, wi):
    """Solid-angle pdf (per sr) with which sample_li(k, p) draws wi; 0 for delta lights and misses."""
    kind = L[k, lay.KIND]
    if kind == POINT or kind == SPOT:
        pdf = lights_point.pdf(L, k, p, wi)
    elif kind == SUN:
        pdf = lights_sun.pdf(L, k, wi)
    else:
        pdf = lights_area.pdf(L, k, p, wi)
    return pdf if np.isfinite(pdf) else 0.0


# --- the table (selection.py) ------------------------------------------------------------------------------------

@kernel
def _select(cdf, u_select):
    """(source, u_rescaled): the table entry u_select falls in and u_select rescaled to [0, 1) inside it."""
    n = cdf.shape[0]
    entry = min(lights_world.count_le(cdf, u_select), n - 1)
    lo = cdf[entry - 1] if entry > 0 else 0.0
    width = cdf[entry] - lo
    u = min(max((u_select - lo) / (width if width > 0 else 1.0), 0.0), 1.0 - 1e-12)
    if entry == 0:
        return GROUP_MESH, u
    if entry == n - 1:
        return GROUP_WORLD, u
    return entry - 1, u


@step
def sample(la, p, u_select, u0, u1):
    """One next-event light sample from p: (wi, dist, target, Li, pdf, is_delta, source, emitter) as
    LightTable.sample.

    pdf per sr including the selection probability (0 when invalid, then Li = 0); dist inf toward the world and
    suns; target the float32-rounded far end of the shadow ray off an emissive triangle, NaN for other sources.
    emitter = (accelerator primitive, b1, b2) of a point on a textured emitter, (-1, 0, 0) otherwise: its Li here
    is 1, and the caller multiplies the sample's estimate by the program's Le at the point (LightTable's
    emitter_radiance there, seen from -wi)."""
    source, u = _select(la.cdf, u_select)
    target = (np.nan, np.nan, np.nan)
    is_delta = False
    emitter = (-1, 0.0, 0.0)
    if source == GROUP_MESH:
        wi, dist, target, Li, pdf, emitter = lights_mesh.sample(la.mesh, p, u, u0, u1)
        pdf = la.p_mesh * pdf
    elif source == GROUP_WORLD:
        wi, Li, pdf = lights_world.sample(la.world, u0, u1)
        dist, pdf = np.inf, pdf * la.p_world
    else:
        wi, dist, Li, pdf, is_delta = sample_li(la.light, source, p, u0, u1)
        pdf = pdf * la.light[source, lay.P_LIGHT]
    if not (np.isfinite(pdf) and pdf > 0.0):
        pdf, Li = 0.0, (0.0, 0.0, 0.0)
    return wi, dist, target, Li, pdf, is_delta, source, emitter


@step
def emitter_pdf(la, prim, dist2, n_y, wi, b1, b2):
    """Light-strategy pdf (per sr) of a BSDF ray that hit emissive accelerator primitive prim at squared distance
    dist2 (n_y its wo-facing normal): p_mesh pdf_area r^2 / |cos theta_y|. b1, b2 (the hit's barycentrics, float32)
    find a textured emitter's cell (mesh_emitters.pdf_area_at)."""
    return la.p_mesh * lights_mesh.pdf_at(la.mesh, prim, dist2, n_y, wi, b1, b2)


@step
def world_escaped(la, d):
    """(Le, pdf) of an escaping direction d: the world's radiance and the light strategy's pdf of d (per sr,
    p_world included); (0, 0, 0) and 0 for a black world. A constant world is not light-sampled: pdf 0."""
    if la.world.black:
        return (0.0, 0.0, 0.0), 0.0
    Le = lights_world.eval_radiance(la.world, d)
    return Le, (la.p_world * lights_world.pdf(la.world, d) if la.p_world > 0.0 else 0.0)


@step
def n_suns(la):
    """The suns with an angle (the ones escaping rays can see)."""
    return la.n_suns


@step
def sun_light(la, k):
    """The Blender light index of sun number k."""
    return la.index[la.n_hittable + k]


@step
def sun_escaped(la, k, d):
    """(Le, pdf) of sun number k seen along an escaping direction d (Escaped.suns, Escaped.sun_pdf): L inside its
    cone, else 0; the light strategy's pdf per sr, p_lights included."""
    i = la.index[la.n_hittable + k]
    L = la.light
    return lights_sun.escaped_radiance(L, i, d), L[i, lay.P_LIGHT] * pdf_li(L, i, (0.0, 0.0, 0.0), d)


@step
def n_hittable(la):
    """The Blender lights a BSDF ray may cross (LightTable.hittable): point/spot with a radius, area with spread."""
    return la.n_hittable


@step
def hittable_light(la, k):
    """The Blender light index of hittable light number k."""
    return la.index[k]


@kernel
def _crossing_t(L, i, o, d, camera):
    """Ray parameter where (o, d) crosses Blender light i (hittable); inf on a miss or when the ray may not see it
    (camera rays: visible_camera; others: use_mis)."""
    if L[i, lay.VISIBLE_CAMERA if camera else lay.USE_MIS] == 0.0:
        return np.inf
    if L[i, lay.KIND] == AREA:
        return lights_area.intersect_t(L, i, o, d)
    return lights_point.intersect_t(L, i, o, d)


@kernel
def _first(L, index, n_hit, o, d, t_surface, camera):
    """(k, Le): see first_crossed."""
    best_t, best = t_surface, -1
    for k in range(n_hit):
        t = _crossing_t(L, index[k], o, d, camera)
        if t < best_t:
            best_t, best = t, k
    if best < 0:
        return -1, (0.0, 0.0, 0.0)
    i = index[best]
    if L[i, lay.KIND] == AREA:
        Le = lights_area.emitted(L, i, o, d)
    else:
        Le = lights_point.emitted(L, i, o, d)
    return best, (Le[0] if np.isfinite(Le[0]) else 0.0, Le[1] if np.isfinite(Le[1]) else 0.0,
                  Le[2] if np.isfinite(Le[2]) else 0.0)


@step
def first_crossed(la, o, d, t_surface, camera):
    """(k, Le): the first hittable light number k the ray o + t d (d unit) crosses before t_surface, -1 for none,
    and the radiance it sees (non-finite channels 0), as LightTable.crossed / analytic.intersect."""
    return _first(la.light, la.index, la.n_hittable, o, d, t_surface, camera)


@kernel
def light_crossed(la, k, o, d, t_surface, camera):
    """(hit, Le): whether hittable light number k is the light the ray (o, d) crosses before t_surface (the
    first one, see the module docstring) and its radiance. O(n_hittable) per call: prefer first_crossed."""
    best, Le = _first(la.light, la.index, la.n_hittable, o, d, t_surface, camera)
    if best == k:
        return True, Le
    return False, (0.0, 0.0, 0.0)


@step
def light_crossed_pdf(la, k, origin, d):
    """Light-strategy pdf (per sr, p_lights included) of direction d from origin toward hittable light number k
    (LightTable.crossed_pdf)."""
    i = la.index[k]
    return la.light[i, lay.P_LIGHT] * pdf_li(la.light, i, origin, d)


@step
def casts_shadow(la, source):
    """Whether a light sample of ``source`` needs a shadow ray: emissive triangles and the world always, Blender
    lights unless their shadows are off."""
    if source >= 0:
        return la.light[source, lay.CAST_SHADOW] != 0.0
    return True
