"""Emissive triangles per row (lights/mesh_emitters.py): a triangle by power, then a point uniform on it.

Triangle j (area A_j, radiance Le_j) is picked with P_j = A_j lum(Le_j) / sum_k A_k lum(Le_k) from its inclusive
CDF; the square-root warp (b1, b2) = (1 - sqrt u0, u1 sqrt u0) makes the point uniform on it, so
pdf_area = P_j / A_j per m^2, and seen from x at distance r:  p(w) = pdf_area r^2 / |cos theta_y|  per sr.
Constant emission only: textured emitters' cells (TexturedCells) are not modelled here (kernels.lights.unsupported).
"""
import numpy as np

from . import vec3
from .jit import kernel

EPS32 = 2.0 ** -24                        # float32 unit roundoff (geometry.py)
GAMMA7 = 7 * EPS32 / (1 - 7 * EPS32)
SAFETY = 16.0
REL_FLOOR = 8 * EPS32

# columns of MeshArrays.tri (E, 11), one row per emitter, and of MeshArrays.prim_data (T', 7) per accelerator primitive
CDF, PRIM, CORNERS = 0, 1, 2            # inclusive CDF of P_j, the accelerator primitive, corners v0, v1, v2 (9)
PDF_AREA, LE, NORMAL = 0, 1, 4          # P_j / A_j (0 for non-emitters), radiance Le (3), unit geometric normal (3)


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
def sample(me, p, u_select, u0, u1):
    """(wi, dist, target, Li, pdf per sr within the mesh group) of a point on an emissive triangle seen from p."""
    tri = me.tri
    if tri.shape[0] == 0:
        zero = (0.0, 0.0, 0.0)
        return zero, 0.0, (np.nan, np.nan, np.nan), zero, 0.0
    j = _choose(tri, u_select)
    prim = int(tri[j, PRIM])
    su = np.sqrt(u0)
    b1 = 1.0 - su
    b2 = u1 * su
    b0 = 1.0 - b1 - b2
    v = CORNERS
    y = (tri[j, v] * b0 + tri[j, v + 3] * b1 + tri[j, v + 6] * b2,
         tri[j, v + 1] * b0 + tri[j, v + 4] * b1 + tri[j, v + 7] * b2,
         tri[j, v + 2] * b0 + tri[j, v + 5] * b1 + tri[j, v + 8] * b2)
    data = me.prim_data
    n_y = (data[prim, NORMAL], data[prim, NORMAL + 1], data[prim, NORMAL + 2])
    to_light = vec3.sub(y, p)
    dist2 = vec3.dot(to_light, to_light)
    dist = np.sqrt(dist2)
    safe = dist if dist > 0 else 1.0
    wi = (to_light[0] / safe, to_light[1] / safe, to_light[2] / safe)
    target = offset_target(y, n_y, vec3.neg(wi))
    pdf = solid_angle_pdf(data[prim, PDF_AREA], dist2, n_y, wi)
    return wi, dist, target, (data[prim, LE], data[prim, LE + 1], data[prim, LE + 2]), pdf


@kernel
def pdf_at(me, prim, dist2, n_y, wi):
    """Solid-angle pdf (per sr, within the mesh group) of a BSDF ray that hit emissive accelerator primitive prim."""
    if prim < 0 or prim >= me.prim_data.shape[0]:
        return 0.0
    return solid_angle_pdf(me.prim_data[prim, PDF_AREA], dist2, n_y, wi)
