"""Emissive triangles per row (lights/mesh_emitters.py): a triangle by power, then a point on it.

Triangle j (area A_j, radiance Le_j) is picked with P_j = A_j lum(Le_j) / sum_k A_k lum(Le_k) from its inclusive
CDF; the square-root warp (b1, b2) = (1 - sqrt u0, u1 sqrt u0) makes the point uniform on it, so
pdf_area = P_j / A_j per m^2, and seen from x at distance r:  p(w) = pdf_area r^2 / |cos theta_y|  per sr.

A textured emitter (a shader program sets its emission: mesh_emitters.TexturedCells) first draws one of the warp's
G x G equal-area cells from its row's CDFs, then (u0, u1) uniform in that cell, so pdf_area = P_j P_c|j G^2 / A_j;
the same uniforms, the same float64 arithmetic as mesh_emitters.sample. Its radiance needs the program, which only
NumPy runs: ``sample`` returns Li = 1 and the point (accelerator primitive, b1, b2), and the wave loop multiplies
the sample's pending contribution by the program's Le there (kernels/path.py).
"""
import numpy as np

from . import vec3
from .jit import kernel

EPS32 = 2.0 ** -24                        # float32 unit roundoff (geometry.py)
GAMMA7 = 7 * EPS32 / (1 - 7 * EPS32)
SAFETY = 16.0
REL_FLOOR = 8 * EPS32

# columns of MeshArrays.tri (E, 11), one row per emitter, and of MeshArrays.prim_data (T', 8) per accelerator primitive
CDF, PRIM, CORNERS = 0, 1, 2            # inclusive CDF of P_j, the accelerator primitive, corners v0, v1, v2 (9)
PDF_AREA, LE, NORMAL, CELL_ROW = 0, 1, 4, 7     # P_j / A_j (0 for non-emitters), radiance Le (3), unit geometric
                                                # normal (3), the textured row in MeshArrays.cells (-1: constant)
# MeshArrays.cells (E_t, G + 2 G^2), one row per textured emitter (TexturedCells): the marginal CDF over i at
# columns 0..G-1, the conditional CDFs over k given i at G + i G + k, P(cell c = i G + k | triangle) at G + G^2 + c
_BELOW_ONE = float(np.nextafter(1.0, 0.0))


@kernel
def solid_angle_pdf(pdf_area, dist2, n_y, wi):
    """An area pdf at y (per m^2) as a solid-angle pdf at x (per sr): pdf_area r^2 / |cos theta_y|, 0 at cos 0."""
    cos_y = abs(vec3.dot(n_y, wi))
    return pdf_area * dist2 / cos_y if cos_y > 0.0 else 0.0


@kernel
def offset_target(y, n_y, w):
    """The shadow ray's far end just off the emitter point y, on the side of direction w (geometry.offset_origin
    with p_error = |y| gamma7), rounded to float32 as the NumPy core's origins are."""
    p_error = (abs(y[0]) * GAMMA7, abs(y[1]) * GAMMA7, abs(y[2]) * GAMMA7)
    dist = SAFETY * vec3.dot((abs(n_y[0]), abs(n_y[1]), abs(n_y[2])), p_error)
    dist = max(dist, REL_FLOOR * max(max(abs(y[0]), abs(y[1])), abs(y[2])))
    side = -1.0 if vec3.dot(n_y, w) < 0.0 else 1.0
    offset = vec3.scale(n_y, dist)
    return (float(np.float32(y[0] + offset[0] * side)), float(np.float32(y[1] + offset[1] * side)),
            float(np.float32(y[2] + offset[2] * side)))


@kernel
def _choose(tri, u):
    """The emitter j with cdf[j-1] <= u < cdf[j] (np.searchsorted(cdf, u, 'right'), at most E - 1)."""
    lo, hi = 0, tri.shape[0]
    while lo < hi:
        mid = (lo + hi) >> 1
        if tri[mid, CDF] <= u:
            lo = mid + 1
        else:
            hi = mid
    return min(lo, tri.shape[0] - 1)


@kernel
def _invert_cdf(cells, row, start, g, u):
    """(x, u rescaled to [0, 1) in x) for the inclusive CDF cells[row, start:start + g] (mesh_emitters._invert_cdf:
    x = min(#{cdf <= u}, g - 1), clipped to [0, 1])."""
    x = 0
    for c in range(g):
        if cells[row, start + c] <= u:
            x += 1
    x = min(x, g - 1)
    lo = cells[row, start + x - 1] if x > 0 else 0.0
    width = cells[row, start + x] - lo
    return x, min(max((u - lo) / (width if width > 0.0 else 1.0), 0.0), 1.0)


@kernel
def sample_cell(me, row, u0, u1):
    """(u0, u1, P_c|j G^2): textured row ``row`` draws its cell (i by u0 from the marginal, k by u1 given i), and
    (u0, u1) uniform in it (mesh_emitters._sample_cell, one row)."""
    g = me.grid
    i, v0 = _invert_cdf(me.cells, row, 0, g, u0)
    k, v1 = _invert_cdf(me.cells, row, g + i * g, g, u1)
    v0 = min((i + v0) / g, _BELOW_ONE)
    v1 = min((k + v1) / g, _BELOW_ONE)
    return v0, v1, me.cells[row, g + g * g + i * g + k] * (g * g)


@kernel
def sample(me, p, u_select, u0, u1):
    """(wi, dist, target, Li, pdf per sr within the mesh group, emitter) of a point on an emissive triangle seen
    from p. emitter = (accelerator primitive, b1, b2) of a point on a textured emitter, whose Li is then 1 (its
    program's Le is applied by the caller), else (-1, 0, 0)."""
    tri = me.tri
    if tri.shape[0] == 0:
        zero = (0.0, 0.0, 0.0)
        return zero, 0.0, (np.nan, np.nan, np.nan), zero, 0.0, (-1, 0.0, 0.0)
    j = _choose(tri, u_select)
    prim = int(tri[j, PRIM])
    data = me.prim_data
    pdf_area = data[prim, PDF_AREA]
    row = int(data[prim, CELL_ROW])
    if row >= 0:
        u0, u1, factor = sample_cell(me, row, u0, u1)
        pdf_area = pdf_area * factor
    su = np.sqrt(u0)
    b1 = 1.0 - su
    b2 = u1 * su
    b0 = 1.0 - b1 - b2
    v = CORNERS
    y = (tri[j, v] * b0 + tri[j, v + 3] * b1 + tri[j, v + 6] * b2,
         tri[j, v + 1] * b0 + tri[j, v + 4] * b1 + tri[j, v + 7] * b2,
         tri[j, v + 2] * b0 + tri[j, v + 5] * b1 + tri[j, v + 8] * b2)
    n_y = (data[prim, NORMAL], data[prim, NORMAL + 1], data[prim, NORMAL + 2])
    to_light = vec3.sub(y, p)
    dist2 = vec3.dot(to_light, to_light)
    dist = np.sqrt(dist2)
    safe = dist if dist > 0 else 1.0
    wi = (to_light[0] / safe, to_light[1] / safe, to_light[2] / safe)
    target = offset_target(y, n_y, vec3.neg(wi))
    pdf = solid_angle_pdf(pdf_area, dist2, n_y, wi)
    if row >= 0:
        return wi, dist, target, (1.0, 1.0, 1.0), pdf, (prim, b1, b2)
    return wi, dist, target, (data[prim, LE], data[prim, LE + 1], data[prim, LE + 2]), pdf, (-1, 0.0, 0.0)


@kernel
def pdf_area_at(me, prim, b1, b2):
    """pdf per m^2 of the point at barycentrics (b1, b2) (Embree's float32 u, v) of emissive primitive prim:
    P_j / A_j, times P_c|j G^2 on a textured emitter, its cell found by the warp's inverse (mesh_emitters.pdf_area_at:
    u0 = (1 - b1)^2, u1 = b2 / (1 - b1), 0 at the corner b1 = 1)."""
    pdf_area = me.prim_data[prim, PDF_AREA]
    row = int(me.prim_data[prim, CELL_ROW])
    if row < 0:
        return pdf_area
    g = me.grid
    su = 1.0 - np.float64(b1)
    u1 = np.float64(b2) / su if su > 0.0 else 0.0
    u0 = su * su
    i = min(max(int(u0 * g), 0), g - 1)
    k = min(max(int(u1 * g), 0), g - 1)
    return pdf_area * me.cells[row, g + g * g + i * g + k] * (g * g)


@kernel
def pdf_at(me, prim, dist2, n_y, wi, b1, b2):
    """Solid-angle pdf (per sr, within the mesh group) of a BSDF ray that hit emissive accelerator primitive prim at
    barycentrics (b1, b2)."""
    if prim < 0 or prim >= me.prim_data.shape[0]:
        return 0.0
    return solid_angle_pdf(pdf_area_at(me, prim, b1, b2), dist2, n_y, wi)
