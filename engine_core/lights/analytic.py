"""Blender's light objects for the estimator: sample_li / pdf_li for next-event estimation, intersect and
escaped_radiance for the BSDF strategy (Cycles lets BSDF rays hit lights: that is how it MIS-weights them).

Every function is vectorised over rows (shading points or rays); ``light_idx`` picks the light of each row, and a
row is handled by its kind's module (point.py: point and spot, sun.py, area.py). Positions are in the
accelerator's rebased frame (world - origin), as the exporter writes them.

    sample_li(lights, light_idx, p, u) -> LightSample        wi toward the light, dist, Li, pdf, is_delta
    pdf_li(lights, light_idx, p, wi)   -> (N,)               the pdf sample_li draws wi with (0 for delta lights)
    intersect(lights, o, d, t_max)     -> (t, light_idx, Le)  first light a ray hits (spheres, disks, area lights)
    escaped_radiance(lights, d)        -> (sun_idx, Le)       suns with an angle, seen by escaping rays

Shadow rays are the caller's: a light is not in the accelerator, so the segment p -> p + wi dist (dist = inf for
the sun) only needs the usual offset at the surface end. Non-finite results become Li = 0, pdf = 0.
"""
import numpy as np

from . import area, point, sun
from .light_set import AREA, POINT, SPOT, SUN, LightSample

MAX_PAIRS = 1 << 20          # ray x light pairs held at once by intersect (about 25 MB per (pairs, 3) float64)


def _rows_by_kind(lights, light_idx):
    kind = lights.kind[light_idx]
    return (((kind == POINT) | (kind == SPOT), point), (kind == SUN, sun), (kind == AREA, area))


def sample_li(lights, light_idx, p, u):
    """One direction toward light ``light_idx`` (N,) int from each point p (N, 3); u (N, 2) uniform in [0, 1).

    Contribution = f |cos theta| Li / pdf (times visibility, divided by the selection probability). Rows whose
    light cannot reach p (behind an area light, outside a spot cone, zero size) get pdf 0 or Li 0.
    """
    light_idx = np.asarray(light_idx, np.int64)
    p, u = np.asarray(p, np.float64), np.asarray(u, np.float64)
    out = LightSample.zeros(len(light_idx))
    for mask, module in _rows_by_kind(lights, light_idx):
        rows = np.flatnonzero(mask)
        if len(rows) == 0:
            continue
        s = module.sample(lights, light_idx[rows], p[rows], u[rows])
        out.wi[rows], out.dist[rows], out.Li[rows], out.pdf[rows], out.is_delta[rows] = \
            s.wi, s.dist, s.Li, s.pdf, s.is_delta
    bad = ~(np.isfinite(out.pdf) & np.all(np.isfinite(out.Li), axis=1) & np.all(np.isfinite(out.wi), axis=1)) \
        | ~(out.pdf > 0.0) | np.isnan(out.dist)
    out.pdf[bad] = 0.0
    out.Li[bad] = 0.0
    out.wi[bad] = 0.0
    return out


def pdf_li(lights, light_idx, p, wi):
    """(N,) solid-angle pdf with which sample_li(light_idx, p) draws wi (N, 3) unit; 0 for delta lights and for
    directions that miss the light. For MIS of a BSDF-sampled ray that hit (or, for the sun, escaped toward) it."""
    light_idx = np.asarray(light_idx, np.int64)
    p, wi = np.asarray(p, np.float64), np.asarray(wi, np.float64)
    out = np.zeros(len(light_idx))
    for mask, module in _rows_by_kind(lights, light_idx):
        rows = np.flatnonzero(mask)
        if len(rows):
            out[rows] = module.pdf(lights, light_idx[rows], p[rows], wi[rows])
    return np.where(np.isfinite(out), out, 0.0)


def hittable(lights):
    """(K,) bool: lights with a surface a ray can hit (point/spot radius > 0, area lights of spread > 0)."""
    point_like = ((lights.kind == POINT) | (lights.kind == SPOT)) & (lights.radius > 0.0)
    return point_like | ((lights.kind == AREA) & (lights.spread > 0.0) & (lights.area > 0.0))


def intersect(lights, o, d, t_max=None, mask=None, max_pairs=MAX_PAIRS):
    """First light surface along each ray: (t (N,) float64, light_idx (N,) int64 or -1, Le (N, 3) radiance).

    o, d: (N, 3) rays (d unit) in the rebased frame; t_max: (N,) or scalar far limit (e.g. the surface hit), None
    = inf; mask: (K,) bool lights to consider (e.g. ``lights.use_mis`` for BSDF rays, ``lights.visible_camera``
    for camera rays; Cycles skips lights without MIS for non-camera rays). The sun is not hit here: see
    escaped_radiance. Lights are tested in chunks of at most max_pairs / N, so 1000 lights stay within memory.
    """
    o, d = np.asarray(o, np.float64), np.asarray(d, np.float64)
    n = len(o)
    best_t = np.full(n, np.inf) if t_max is None else np.broadcast_to(np.asarray(t_max, np.float64), n).copy()
    best_idx = np.full(n, -1, np.int64)
    candidates = hittable(lights) if mask is None else hittable(lights) & np.asarray(mask, bool)
    if n and candidates.any():
        chunk = max(1, max_pairs // n)
        for module, kinds in ((point, (POINT, SPOT)), (area, (AREA,))):
            rows_all = np.flatnonzero(candidates & np.isin(lights.kind, kinds))
            for start in range(0, len(rows_all), chunk):
                rows = rows_all[start:start + chunk]
                t = module.intersect_t(lights, rows, o, d)           # (N, C)
                j = np.argmin(t, axis=1)
                t_j = t[np.arange(n), j]
                closer = t_j < best_t
                best_t[closer], best_idx[closer] = t_j[closer], rows[j[closer]]
    Le = np.zeros((n, 3))
    hit = best_idx >= 0
    if not hit.any():
        return np.full(n, np.inf), best_idx, Le
    for mask_k, module in _rows_by_kind(lights, np.where(hit, best_idx, 0)):
        rows = np.flatnonzero(mask_k & hit)
        if len(rows):
            Le[rows] = module.emitted(lights, best_idx[rows], o[rows], d[rows])
    t_out = np.where(hit, best_t, np.inf)
    return t_out, best_idx, np.where(np.isfinite(Le), Le, 0.0)


def escaped_radiance(lights, d):
    """Suns with a nonzero angle seen along escaping directions d (N, 3): (sun_idx (S,), Le (N, S, 3)).

    Cycles never shows an angle-0 sun to escaping rays (it is a delta direction, reached by NEE only).
    """
    return sun.escaped_radiance(lights, d)

