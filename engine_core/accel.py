"""Ray queries through Embree (embreex): closest hit and occlusion on (N, 3) float32 ray arrays.

Geometry is rebased to camera-relative coordinates in float64 before the float32 cast, so scenes far from the origin
keep their precision where the camera looks. Degenerate and non-finite triangles are dropped before the build, and
so are triangles over FAR_ABSOLUTE across, which float32 intersection cannot see (Embree's products overflow; Cycles
does not render them either); ``tri_idx`` maps Embree's primitive ids back to the scene's triangles. Triangles far
larger than the rest of the scene (OUTLIER_RATIO) are kept, but flagged: the scene's bounds leave them out.
Embree's ``run()`` releases the GIL, so two threads can trace at once.
"""
import threading
import time

import numpy as np
from embreex import rtcore as rtc
from embreex import rtcore_scene as rtcs
from embreex.mesh_construction import TriangleMesh

from .records import Hits
from .vec import finite_rows

# Measured against Cycles (bpy 5.3) with a sliver triangle reaching up from a 1 m scene: both render it up to
# 1e18 m and neither from 1e20 m on (float32 edge products overflow). Beyond FAR_ABSOLUTE it is dropped (and said).
FAR_ABSOLUTE = 1e18
# A triangle over 2^20 times the scene's robust extent is most likely a stray vertex (a 1000 km ground plane under a
# 1 m object is not one): it still renders, but the scene's bounds (the sun's and world's share of light samples)
# ignore it. A 1e30 m triangle once gave the sun every light sample: the area lights went unsampled (fireflies).
OUTLIER_RATIO = 2.0 ** 20


def robust_extent(points):
    """The scene's size in m, blind to a few outliers: the largest side of the box between the 1st and 99th
    percentile of the points' coordinates (lower/higher picks, so one stray vertex of seven is still excluded)."""
    if len(points) == 0:
        return 0.0
    lo = np.percentile(points, 1, axis=0, method="higher")
    hi = np.percentile(points, 99, axis=0, method="lower")
    return float(np.max(hi - lo))


def _triangle_geometry(rebased, finite, tris, chunk=1 << 20):
    """Per triangle, from the float32 vertices (V, 3) Embree sees: (n (T, 3) float64 unnormalised normal e1 x e2,
    its length (T,), the largest side of the bounding box (T,) in m, all vertices finite (T,) bool).
    Worked in chunks of ``chunk`` triangles, so the float64 temporaries stay ~200 MB whatever the scene's size
    (on the whole scene at once they cost ~200 B per triangle: 2.4 GB at 12 M triangles)."""
    count = len(tris)
    n, length, extent = np.empty((count, 3)), np.empty(count), np.empty(count)
    finite_tri = np.empty(count, bool)
    for a in range(0, count, chunk):
        rows = slice(a, min(a + chunk, count))
        v = np.take(rebased, tris[rows], axis=0).astype(np.float64)        # (C, 3, 3)
        e1, e2 = v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]
        n[rows] = np.stack([e1[:, 1] * e2[:, 2] - e1[:, 2] * e2[:, 1], e1[:, 2] * e2[:, 0] - e1[:, 0] * e2[:, 2],
                            e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]], axis=1)
        length[rows] = np.sqrt(np.einsum("ij,ij->i", n[rows], n[rows]))
        extent[rows] = np.max(v.max(axis=1) - v.min(axis=1), axis=1)
        finite_tri[rows] = np.take(finite, tris[rows]).all(axis=1)
    return n, length, extent, finite_tri


class Accel:
    """An Embree BVH over the scene's valid triangles, in the frame ``world - origin``."""

    def __init__(self, positions, triangles, origin):
        self.origin = np.asarray(origin, np.float64)          # (3,) world position of the frame's origin
        with np.errstate(over="ignore", invalid="ignore"):    # beyond float32's range is non-finite: dropped
            rebased = (np.asarray(positions, np.float64).reshape(-1, 3) - self.origin).astype(np.float32)
        finite = np.isfinite(rebased).all(axis=1)
        rebased[~finite] = 0.0
        tris = np.asarray(triangles, np.int64).reshape(-1, 3)
        # Validity and normals from the float32 vertices Embree sees, so the side of a surface is judged
        # consistently and a triangle that collapses in float32 is dropped too.
        n, length, extent, finite_tri = _triangle_geometry(rebased, finite, tris)
        self.scene_extent = robust_extent(rebased[finite])
        far = finite_tri & (extent > FAR_ABSOLUTE)
        valid = finite_tri & ~far & (length > 0.0)
        outlier = valid & (extent > OUTLIER_RATIO * max(self.scene_extent, 1e-30))
        self.n_nonfinite = int(np.count_nonzero(~finite_tri))  # a vertex NaN, inf or beyond float32's range
        self.n_far = int(np.count_nonzero(far))                # dropped: beyond float32 intersection
        self.n_outliers = int(np.count_nonzero(outlier))       # kept, left out of the scene's bounds
        self.far_extent = float(extent[far | outlier].max()) if self.n_far + self.n_outliers else 0.0
        self.tri_idx = np.flatnonzero(valid)                   # (T',) int64, scene triangle of each Embree prim
        self.in_bounds = ~outlier[valid]                       # (T',) bool: counts for the scene's bounds
        self.vertices = np.take(rebased, tris[valid], axis=0)  # (T', 3, 3) float32, rebased
        self.normals = n[valid] / length[valid][:, None]       # (T', 3) float64 unit geometric normals
        self.n_dropped = int(len(tris) - len(self.tri_idx))
        self.rays = 0                 # rays traced so far (closest-hit and shadow)
        self.bad_rays = 0             # non-finite rays kept from Embree
        self.seconds = 0.0            # thread-seconds spent inside Embree's run()
        self._lock = threading.Lock()
        self._scene = None
        if len(self.tri_idx):
            self._scene = rtcs.EmbreeScene(rtc.EmbreeDevice(), robust=True)
            # indexed (shared vertices): a faster build and less memory than a triangle soup, same primitives
            TriangleMesh(self._scene, rebased, np.ascontiguousarray(tris[valid], np.int32))
            # Commit now: run() commits lazily and two threads must not race to do it.
            self._scene.run(np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], np.float32))

    def intersect(self, o, d, t_max=None):
        """Closest hit of rays o + t d, t in (0, t_max]; o, d (N, 3) float32 in the rebased frame.

        Returns Hits with prim = -1 on a miss. ``t_max`` may be a scalar or (N,) array (default: infinity).
        """
        n = len(o)
        if self._scene is None or n == 0:
            return Hits.misses(n)
        far = _t_far(n, t_max)
        o, d, ok = self._finite_rays(o, d)
        start = time.perf_counter()
        r = self._scene.run(o, d, dists=far, output=1)
        self._count(n, start)
        prim = r["primID"].astype(np.int64)
        if ok is not None:
            prim[~ok] = -1
        return Hits(t=r["tfar"], prim=prim, u=r["u"], v=r["v"])

    def occluded(self, o, d, t_max):
        """True where anything blocks o + t d for t in (0, t_max); (N,) bool."""
        n = len(o)
        if self._scene is None or n == 0:
            return np.zeros(n, bool)
        far = _t_far(n, t_max)
        o, d, ok = self._finite_rays(o, d)
        start = time.perf_counter()
        r = self._scene.run(o, d, dists=far, query="OCCLUDED")
        self._count(n, start)
        return (r != -1) if ok is None else (r != -1) & ok

    def _finite_rays(self, o, d):
        """Contiguous float32 rays with every non-finite one replaced by a harmless ray (it never reaches Embree);
        returns (o, d, ok) with ok None when all were finite."""
        o, d = np.ascontiguousarray(o, np.float32), np.ascontiguousarray(d, np.float32)
        ok = finite_rows(o, d)
        if ok is None:
            return o, d, None
        with self._lock:
            self.bad_rays += int(np.count_nonzero(~ok))
        o, d = o.copy(), d.copy()
        o[~ok] = 0.0
        d[~ok] = (0.0, 0.0, 1.0)
        return o, d, ok

    def _count(self, n, start):
        elapsed = time.perf_counter() - start
        with self._lock:
            self.rays += n
            self.seconds += elapsed


def _t_far(n, t_max):
    if t_max is None:
        return np.full(n, 3.0e38, np.float32)
    far = np.empty(n, np.float32)
    far[:] = np.minimum(t_max, 3.0e38)   # a fresh array: Embree writes the hit distance into it
    return far
