"""Hit points, normals and ray spawning with a floating-point error bound.

embreex fixes tnear = 0, so a spawned ray would re-hit its own triangle about half the time. The hit point is
rebuilt from barycentrics, its rounding error bounded per component (pbrt-v4's gamma(7) bound for barycentric
interpolation), and the origin pushed along the geometric normal past that bound, toward the side the ray leaves on.
"""
import numpy as np

from .records import SurfaceInteraction
from .vec import dot, max_rgb, normalize, take

_EPS32 = 2.0 ** -24                         # float32 unit roundoff (vertices are float32)
GAMMA7 = 7 * _EPS32 / (1 - 7 * _EPS32)
_SAFETY = 16.0                              # measured: 0 false self-hits at scales 1e-4..1e6 with this factor
_REL_FLOOR = 8 * _EPS32                     # at least 8 float32 ulps of the point's magnitude


def surface_interaction(accel, hits, d, material_idx, corner_normals=None):
    """Expand hit rows (all must be hits) into a SurfaceInteraction.

    d: (N, 3) ray directions (unit); material_idx: (T,) material row per scene triangle; corner_normals:
    (T', 3, 3) per accelerator primitive or None (flat shading). The shading normal is the barycentric
    interpolation of the corner normals, normalised and turned to the side of the (wo-facing) geometric normal.
    """
    prim = hits.prim
    verts = take(accel.vertices, prim)                    # (N, 3, 3) float32
    b1 = hits.u.astype(np.float64)[:, None]
    b2 = hits.v.astype(np.float64)[:, None]
    b0 = 1.0 - b1 - b2
    t0, t1, t2 = b0 * verts[:, 0], b1 * verts[:, 1], b2 * verts[:, 2]
    p = t0 + t1 + t2
    p_error = GAMMA7 * (np.abs(t0) + np.abs(t1) + np.abs(t2))
    wo = -np.asarray(d, np.float64)
    ng = take(accel.normals, prim)
    front = dot(ng, wo) >= 0.0
    ng = ng * np.where(front, 1.0, -1.0)[:, None]
    if corner_normals is None:
        ns = ng
    else:
        cn = take(corner_normals, prim)
        ns = normalize(b0 * cn[:, 0] + b1 * cn[:, 1] + b2 * cn[:, 2])
        ns = ns * np.where(dot(ns, ng) < 0.0, -1.0, 1.0)[:, None]
        degenerate = ~(dot(ns, ns) > 0.0)
        if degenerate.any():                                       # degenerate interpolation: fall back to ng
            ns[degenerate] = ng[degenerate]
    tri = accel.tri_idx[prim]
    return SurfaceInteraction(p=p, p_error=p_error, ng=ng, ns=ns, front=front, wo=wo, material=material_idx[tri],
                              prim=tri, offset=spawn_offset(p, p_error, ng), b1=hits.u, b2=hits.v)


def shading_normals(accel, corner_normals, chunk=1 << 18):
    """The accelerator's (T', 3, 3) corner normals, or None when every corner normal is its face's geometric normal
    (flat shading everywhere): the estimator then skips the interpolation (model only what the scene needs).
    Judged in chunks of ``chunk`` triangles, stopping at the first smooth one (a smooth mesh: after one chunk)."""
    if corner_normals is None or len(corner_normals) == 0:
        return None
    for a in range(0, len(corner_normals), chunk):
        cosine = np.abs(np.einsum("tkj,tj->tk", corner_normals[a:a + chunk], accel.normals[a:a + chunk]))
        if not np.all(cosine >= 1.0 - 1e-6):
            return corner_normals
    return None


def spawn_offset(p, p_error, ng):
    """The push off the surface that a spawned ray needs, toward ng's side: (N, 3) float64 = dist ng.

    dist = SAFETY * (|ng| . p_error), floored at a few ulps of |p|; it scales with the hit point's magnitude, so it
    works at any scene scale. Computed once per vertex and shared by its shadow and continuation rays.
    """
    dist = _SAFETY * dot(np.abs(ng), p_error)
    dist = np.maximum(dist, _REL_FLOOR * max_rgb(np.abs(p)))
    return dist[:, None] * ng


def spawn_origin(p, offset, ng, w):
    """Ray origin above the surface on the side of direction w: p +- offset (spawn_offset); (N, 3) float32."""
    side = np.where(dot(ng, w) < 0.0, -1.0, 1.0)
    return (p + offset * side[:, None]).astype(np.float32)


def offset_origin(p, p_error, ng, w):
    """Ray origin above the surface on the side of direction w; (N, 3) float32 (spawn_offset, spawn_origin)."""
    return spawn_origin(p, spawn_offset(p, p_error, ng), ng, w)
