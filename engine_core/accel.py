"""Ray queries through Embree (embreex): closest hit and occlusion on (N, 3) float32 ray arrays.

Geometry is rebased to camera-relative coordinates in float64 before the float32 cast, so scenes far from the origin
keep their precision where the camera looks. Degenerate and non-finite triangles are dropped before the build, and
so are triangles over FAR_ABSOLUTE across, which float32 intersection cannot see (Embree's products overflow; Cycles
does not render them either); ``tri_idx`` maps Embree's primitive ids back to the scene's triangles. Triangles far
larger than the rest of the scene (OUTLIER_RATIO) are kept, but flagged: the scene's bounds leave them out.
Embree's ``run()`` releases the GIL, so two threads can trace at once.
"""
import ctypes
import glob
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import embreex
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
# Threads for the NumPy preparation of the triangles (each chunk its own rows: the same bits on any count).
THREADS = max(1, min(2, os.cpu_count() or 1))


def robust_extent(points):
    """The scene's size in m, blind to a few outliers: the largest side of the box between the 1st and 99th
    percentile of the points' coordinates (lower/higher picks, so one stray vertex of seven is still excluded)."""
    if len(points) == 0:
        return 0.0
    lo = np.percentile(points, 1, axis=0, method="higher")
    hi = np.percentile(points, 99, axis=0, method="lower")
    return float(np.max(hi - lo))


def _triangle_geometry(rebased, finite, tris, chunk=1 << 18):
    """Per triangle, from the float32 vertices (V, 3) Embree sees: (n (T, 3) float64 unnormalised normal e1 x e2,
    its length (T,), the largest side of the bounding box (T,) in m, all vertices finite (T,) bool).
    Worked in chunks of ``chunk`` triangles on THREADS threads (NumPy releases the GIL; each chunk writes its own
    rows, so the result does not depend on the thread count), so the float64 temporaries stay ~50 MB per thread
    whatever the scene's size. Every value is the float64 arithmetic of the float32 corners, bit for bit as on
    float64 copies of them: the corners are gathered in float32 and widened only where float64 is needed (the
    box's sides are float32 max - min, widened before the subtraction)."""
    count = len(tris)
    n, length, extent = np.empty((count, 3)), np.empty(count), np.empty(count)
    finite_tri = np.empty(count, bool)
    all_finite = bool(finite.all())

    def rows_of(a):
        rows = slice(a, min(a + chunk, count))
        v = np.take(rebased, tris[rows], axis=0)                           # (C, 3, 3) float32
        v0 = v[:, 0].astype(np.float64)
        e1, e2 = v[:, 1] - v0, v[:, 2] - v0                                # float64
        nr = n[rows]
        for k, (i, j) in enumerate(((1, 2), (2, 0), (0, 1))):            # e1 x e2, component k
            np.multiply(e1[:, i], e2[:, j], out=nr[:, k])
            nr[:, k] -= e1[:, j] * e2[:, i]
        length[rows] = np.sqrt(np.einsum("ij,ij->i", nr, nr))
        # elementwise maxima over the corners and axes: the values of max(axis=...), four times faster
        side = (np.maximum(np.maximum(v[:, 0], v[:, 1]), v[:, 2]).astype(np.float64)
                - np.minimum(np.minimum(v[:, 0], v[:, 1]), v[:, 2]))
        extent[rows] = np.maximum(np.maximum(side[:, 0], side[:, 1]), side[:, 2])
        finite_tri[rows] = True if all_finite else np.take(finite, tris[rows]).all(axis=1)
    _parallel(rows_of, range(0, count, chunk))
    return n, length, extent, finite_tri


def _parallel(fn, items):
    """fn(item) for every item on THREADS threads (NumPy releases the GIL in its loops); re-raises the first error."""
    items = list(items)
    if len(items) < 2 or THREADS < 2:
        for item in items:
            fn(item)
        return
    with ThreadPoolExecutor(THREADS) as pool:
        for _ in pool.map(fn, items):
            pass


def _take_rows(table, idx, chunk=1 << 20):
    """np.take(table, idx, axis=0) gathered in chunks on THREADS threads (the same array)."""
    out = np.empty(idx.shape + table.shape[1:], table.dtype)

    def rows_of(a):
        np.take(table, idx[a:a + chunk], axis=0, out=out[a:a + chunk])
    _parallel(rows_of, range(0, len(idx), chunk))
    return out


class Accel:
    """An Embree BVH over the scene's valid triangles, in the frame ``world - origin``; with ``placements``
    (placement.Placements) also over their copies, as Embree instances (Instanced): that accelerator is traced by
    the compiled kernels only (kernels/embree.py: a hit carries the copy), never by intersect and occluded."""

    def __init__(self, positions, triangles, origin, placements=None):
        self.origin = np.asarray(origin, np.float64)          # (3,) world position of the frame's origin
        self.instanced = None         # Instanced: the placed copies (their Embree scenes and arrays), or None
        positions = np.asarray(positions, np.float64).reshape(-1, 3)
        # one spare row: Embree reads a shared vertex buffer 16 bytes at a time (its last 4 bytes are padding)
        padded = np.zeros((len(positions) + 1, 3), np.float32)
        rebased = padded[:-1]
        with np.errstate(over="ignore", invalid="ignore"):    # beyond float32's range is non-finite: dropped
            np.subtract(positions, self.origin, out=rebased, casting="same_kind")
        finite = np.isfinite(rebased).all(axis=1)
        rebased[~finite] = 0.0
        tris = np.asarray(triangles, np.int64).reshape(-1, 3)
        self._scene = None
        self._build = None            # the thread committing the BVH (shared buffers), joined by finish()
        corners = np.ascontiguousarray(tris, np.int32)        # (T, 3) vertex ids as Embree reads them
        if placements is not None and _embree() is None:
            raise RuntimeError("placed copies need Embree's C API, which this embreex does not expose")
        if len(tris) and _embree() is not None and placements is None:
            # Speculatively over every triangle: usually all are valid, and then the BVH builds while NumPy
            # judges them (the same buffers, so the same BVH); otherwise it is dropped and rebuilt below.
            self._scene, self._build = _embree_scene(padded, corners)
        # Validity and normals from the float32 vertices Embree sees, so the side of a surface is judged
        # consistently and a triangle that collapses in float32 is dropped too.
        n, length, extent, finite_tri = _triangle_geometry(rebased, finite, tris)
        if placements is not None:
            from .instanced import Instanced      # (it builds on this module's Embree helpers)
            self.instanced = Instanced(placements, self.origin)
        self.scene_extent = robust_extent(rebased[finite] if self.instanced is None else
                                          np.concatenate([rebased[finite], self.instanced.xf[:, :, 3]]))
        far = finite_tri & (extent > FAR_ABSOLUTE)
        valid = finite_tri & ~far & (length > 0.0)
        outlier = valid & (extent > OUTLIER_RATIO * max(self.scene_extent, 1e-30))
        placed = self.instanced
        self.n_nonfinite = int(np.count_nonzero(~finite_tri)) + (0 if placed is None else placed.n_nonfinite)
        self.n_far = int(np.count_nonzero(far)) + (0 if placed is None else placed.n_far)
        self.n_outliers = int(np.count_nonzero(outlier))       # kept, left out of the scene's bounds
        self.far_extent = max(float(extent[far | outlier].max()) if np.any(far | outlier) else 0.0,
                              0.0 if placed is None else placed.far_extent)
        every = bool(valid.all())                              # the usual case: no copies through a mask
        self.tri_idx = np.flatnonzero(valid)                   # (T',) int64, scene triangle of each Embree prim
        self.in_bounds = ~outlier[valid]                       # (T',) bool: counts for the scene's bounds
        self.positions = rebased                               # (V, 3) float32, rebased (the Embree vertices)
        self.prim_corners = corners if every else corners[valid]   # (T', 3) int32 vertex ids of each prim
        self.n_dropped = int(len(tris) - len(self.tri_idx)) + (0 if placed is None else placed.n_dropped)
        self.rays = 0                 # rays traced so far (closest-hit and shadow)
        self.bad_rays = 0             # non-finite rays kept from Embree
        self.seconds = 0.0            # thread-seconds spent inside Embree's run()
        self.hit_queries = 0          # closest-hit calls, and the rays they carried: the mean wave occupancy
        self.hit_rays = 0
        self._lock = threading.Lock()
        if self._scene is not None and not every:              # the speculative BVH holds dropped triangles
            self.finish()
            self._scene = self._build = None
        if placed is not None:
            self.handle, self._build = placed.build(padded, self.prim_corners)
        else:
            if self._scene is None and len(self.tri_idx):
                self._scene, self._build = _embree_scene(padded, self.prim_corners)
            self.handle = _scene_handle(self._scene)   # the RTCScene, for compiled queries (kernels/embree)
        # while Embree builds (it releases the GIL), the per-primitive arrays the estimator reads
        self.vertices = _take_rows(rebased, self.prim_corners)  # (T', 3, 3) float32, rebased
        if every:
            n /= length[:, None]
            self.normals = n                                   # (T', 3) float64 unit geometric normals
        else:
            self.normals = n[valid] / length[valid][:, None]

    def finish(self):
        """Wait for the BVH build; call before tracing or forking (prepare() does). Idempotent."""
        build = self._build          # kept: every tracing thread joins it (a finished thread returns at once)
        if build is not None:
            build.join()
            if build.error is not None:
                raise build.error

    def intersect(self, o, d, t_max=None):
        """Closest hit of rays o + t d, t in (0, t_max]; o, d (N, 3) float32 in the rebased frame.

        Returns Hits with prim = -1 on a miss. ``t_max`` may be a scalar or (N,) array (default: infinity).
        """
        n = len(o)
        self._not_instanced()
        if self._scene is None or n == 0:
            return Hits.misses(n)
        self.finish()
        far = _t_far(n, t_max)
        o, d, ok = self._finite_rays(o, d)
        start = time.perf_counter()
        r = self._scene.run(o, d, dists=far, output=1)
        self._count(n, start)
        with self._lock:
            self.hit_queries += 1
            self.hit_rays += n
        prim = r["primID"].astype(np.int64)
        if ok is not None:
            prim[~ok] = -1
        return Hits(t=r["tfar"], prim=prim, u=r["u"], v=r["v"])

    def occluded(self, o, d, t_max):
        """True where anything blocks o + t d for t in (0, t_max); (N,) bool."""
        n = len(o)
        self._not_instanced()
        if self._scene is None or n == 0:
            return np.zeros(n, bool)
        self.finish()
        far = _t_far(n, t_max)
        o, d, ok = self._finite_rays(o, d)
        start = time.perf_counter()
        r = self._scene.run(o, d, dists=far, query="OCCLUDED")
        self._count(n, start)
        return (r != -1) if ok is None else (r != -1) & ok

    def _not_instanced(self):
        # embreex's run() would neither see the copies nor tell which one was hit
        if self.instanced is not None and self.handle is not None:
            raise RuntimeError("an accelerator with placed copies is traced by the compiled kernels only")

    def count_traced(self, hit_rays, shadow_rays, queries):
        """Count rays traced outside intersect and occluded (compiled single-ray queries, kernels/embree.py): the
        time inside Embree is not measured there."""
        with self._lock:
            self.rays += hit_rays + shadow_rays
            self.hit_queries += queries
            self.hit_rays += hit_rays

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


# ------------------------------------------------------------------------------ the BVH over shared NumPy buffers
# embreex's TriangleMesh copies vertices and indices one Python-level item at a time (8 s for 8 M triangles, with
# the GIL held) and commits inside run() (the GIL held again). Embree's C API takes the NumPy buffers as they are
# (rtcSetSharedGeometryBuffer) and its rtcCommitScene, called through ctypes, releases the GIL: the build runs
# while NumPy prepares the rest. The same primitives, the same default build quality, the same hits bit for bit.
# It needs the RTCScene and RTCDevice handles inside embreex's objects (the first field after the object header in
# the pinned 4.4.0.post1); the layout is checked, and anything unexpected takes embreex's own route.
_RTC_GEOMETRY_TYPE_TRIANGLE, _RTC_BUFFER_TYPE_INDEX, _RTC_BUFFER_TYPE_VERTEX = 0, 0, 1
_RTC_FORMAT_UINT3, _RTC_FORMAT_FLOAT3 = 0x5003, 0x9003
_HANDLE_OFFSET = 16            # CPython object header (refcount, type); embreex's handle is the next field
_embree_lib = []


def embree_library():
    """The path of the libembree4 embreex loaded, where each platform's wheel puts it, or None: Linux (auditwheel)
    embreex.libs/libembree4-<hash>.so.4, Windows (delvewheel) embreex.libs/embree4.dll, macOS (delocate)
    embreex/.dylibs/libembree4.4.dylib."""
    base = os.path.dirname(os.path.dirname(embreex.__file__))
    for pattern in (os.path.join(base, "embreex.libs", "*embree4*"), os.path.join(base, "embreex", ".dylibs",
                                                                                   "libembree4*")):
        found = sorted(glob.glob(pattern))
        if found:
            return found[0]
    return None


def _embree():
    """ctypes handle on the libembree4 embreex loaded (the same library, so handles are shared), or None."""
    if not _embree_lib:
        lib = None
        try:
            found = embree_library()
            if found and rtcs.EmbreeScene.__basicsize__ == 40 and rtc.EmbreeDevice.__basicsize__ == 24:
                lib = ctypes.CDLL(found)
                vp, uint, size = ctypes.c_void_p, ctypes.c_uint, ctypes.c_size_t
                for name, res, args in (("rtcNewGeometry", vp, [vp, ctypes.c_int]),
                                        ("rtcSetSharedGeometryBuffer", None,
                                         [vp, ctypes.c_int, uint, ctypes.c_int, vp, size, size, size]),
                                        ("rtcCommitGeometry", None, [vp]), ("rtcAttachGeometry", uint, [vp, vp]),
                                        ("rtcReleaseGeometry", None, [vp]), ("rtcGetSceneDevice", vp, [vp]),
                                        ("rtcReleaseDevice", None, [vp]), ("rtcCommitScene", None, [vp])):
                    getattr(lib, name).restype, getattr(lib, name).argtypes = res, args
        except (OSError, AttributeError):
            lib = None
        _embree_lib.append(lib)
    return _embree_lib[0]


def _scene_handle(scene):
    """The RTCScene inside an embreex EmbreeScene (the layout checked as _embree checks it), or None."""
    if scene is None or rtcs.EmbreeScene.__basicsize__ != 40:
        return None
    return ctypes.c_void_p.from_address(id(scene) + _HANDLE_OFFSET).value or None


class _Build(threading.Thread):
    """rtcCommitScene on its own thread. It holds the scene and its shared buffers until the build is done: an
    Accel dropped before anything traced (never finish()ed) must not free them under Embree."""
    def __init__(self, lib, scene_ptr, keep):
        super().__init__(daemon=True)
        self.lib, self.scene_ptr, self.keep, self.error = lib, scene_ptr, keep, None

    def run(self):
        try:
            self.lib.rtcCommitScene(self.scene_ptr)
        except Exception as exc:      # reported by finish()
            self.error = exc
        finally:
            self.keep = None


def _embree_scene(padded, corners):
    """(EmbreeScene, build thread or None) over vertices padded (V + 1, 3) float32 (the last row is padding) and
    corners (T', 3) int32; both must outlive the scene (the Accel keeps them)."""
    device = rtc.EmbreeDevice()
    scene = rtcs.EmbreeScene(device, robust=True)
    lib = _embree()
    read = (lambda obj: ctypes.c_void_p.from_address(id(obj) + _HANDLE_OFFSET).value)
    scene_ptr, device_ptr = (read(scene), read(device)) if lib is not None else (None, None)
    if lib is None or not scene_ptr or not device_ptr or lib.rtcGetSceneDevice(scene_ptr) != device_ptr:
        # indexed (shared vertices): a faster build and less memory than a triangle soup, same primitives
        TriangleMesh(scene, padded[:-1], corners)
        # Commit now: run() commits lazily and two threads must not race to do it.
        scene.run(np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], np.float32))
        return scene, None
    lib.rtcReleaseDevice(device_ptr)          # rtcGetSceneDevice took a reference
    geom = lib.rtcNewGeometry(device_ptr, _RTC_GEOMETRY_TYPE_TRIANGLE)
    lib.rtcSetSharedGeometryBuffer(geom, _RTC_BUFFER_TYPE_VERTEX, 0, _RTC_FORMAT_FLOAT3, padded.ctypes.data, 0,
                                   12, len(padded) - 1)
    lib.rtcSetSharedGeometryBuffer(geom, _RTC_BUFFER_TYPE_INDEX, 0, _RTC_FORMAT_UINT3, corners.ctypes.data, 0,
                                   12, len(corners))
    lib.rtcCommitGeometry(geom)
    lib.rtcAttachGeometry(scene_ptr, geom)
    lib.rtcReleaseGeometry(geom)
    scene.is_committed = 1                    # run() must not commit again: the build thread does
    build = _Build(lib, scene_ptr, (scene, padded, corners))
    build.start()
    return scene, build
