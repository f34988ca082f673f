"""Visibility V(x, y) of a shadow ray, through surfaces that let light straight through (Transparent BSDF, alpha).

    T(x, y) = prod_k t_k   over the transparent surfaces the segment crosses (at most MAX_TRANSPARENT),
              0            if it meets an opaque one (or more transparent ones than that)

t_k is the transparent lobe's weight at crossing k (its colour: a Principled BSDF's 1 - alpha, per hit when a
texture drives it), as Cycles' transparent shadows multiply it. A scene without a transparent lobe asks Embree
one occlusion query per ray, as before; otherwise each layer costs one closest-hit query on the rays still open.
"""
import numpy as np

from .. import geometry
from ..bsdfs import principled
from ..vec import max_rgb, take
from . import ray_state, shading

MAX_TRANSPARENT = 8          # Cycles' default Light Paths > Transparent bounces


def transmittance(scene, o, d, t_max, state=None):
    """T (N, 3) float64 along rays o + t d, t in (0, t_max) (o, d (N, 3) float32, rebased frame; t_max (N,));
    ``state``: the shadow rays' ray_state (Light Path node) or None."""
    n = len(o)
    T = np.ones((n, 3))
    if principled.TRANSPARENT not in scene.active_lobes:
        T[scene.accel.occluded(o, d, t_max)] = 0.0
        return T
    rows = np.arange(n)
    t_left = np.asarray(t_max, np.float32).copy()
    for layer in range(MAX_TRANSPARENT + 1):
        if len(rows) == 0:
            break
        hits = scene.accel.intersect(o, d, t_left)
        hit = hits.hit & (hits.t < t_left)
        if not hit.any():
            break
        rows, o, d, t_left, hits = rows[hit], o[hit], d[hit], t_left[hit], hits.take(hit)
        t_start = np.asarray(t_max, np.float64)[rows] - t_left.astype(np.float64)   # length before this segment
        if layer == MAX_TRANSPARENT:
            T[rows] = 0.0
            break
        si = geometry.surface_interaction(scene.accel, hits, d.astype(np.float64), scene.material_idx,
                                          scene.corner_normals)
        if state is not None:
            si.ray_state = ray_state.at_hits({k: v[rows] for k, v in state.items()}, t_start + hits.t)
        si.values = shading.shader_values(scene, si)
        t_k = (si.values["transparent"] if si.values is not None and "transparent" in si.values
               else take(scene.materials.transparent, si.material))
        T[rows] *= t_k
        open_ = max_rgb(t_k) > 0.0
        rows, d, t_left = rows[open_], d[open_], (t_left - hits.t)[open_]
        si = si.take(open_)
        o = geometry.spawn_origin(si.p, si.offset, si.ng, d.astype(np.float64))
    return T
