"""Placed copies of prototypes as Embree instances: one BVH per prototype (object space) under one top-level BVH
holding the scene's own triangles and an instance array (RTC_GEOMETRY_TYPE_INSTANCE_ARRAY) of the copies' matrices,
so N copies of a T-triangle mesh cost N matrices and one T-triangle BVH, not N T triangles.

A hit on a copy carries the instance array's geometry id in RTCHit.instID and the copy in instPrimID, its primID
counting the prototype's valid triangles (kernels/embree.py reads them; kernels/geometry.instance_surface turns the
object-space triangle into the world-space hit). Only the compiled kernels trace this accelerator: embreex's run()
returns neither field.

Each prototype is judged as accel.Accel judges triangles (non-finite, degenerate, over FAR_ABSOLUTE across), in
object space; a copy is dropped, and its triangles counted, where its matrix is not finite, is singular (a zero
scale: nothing to see) or would stretch its prototype over FAR_ABSOLUTE. Matrices are rebased to the accelerator's
frame in float64 before the float32 cast, as the vertices are.
"""
import ctypes
import threading
from collections import namedtuple

import numpy as np
from embreex import rtcore as rtc

from .accel import FAR_ABSOLUTE, _HANDLE_OFFSET, _embree, _triangle_geometry

_RTC_GEOMETRY_TYPE_TRIANGLE, _RTC_GEOMETRY_TYPE_INSTANCE_ARRAY = 0, 122
_RTC_BUFFER_TYPE_INDEX, _RTC_BUFFER_TYPE_VERTEX, _RTC_BUFFER_TYPE_TRANSFORM = 0, 1, 23
_RTC_FORMAT_UINT, _RTC_FORMAT_UINT3, _RTC_FORMAT_FLOAT3 = 0x5001, 0x5003, 0x9003
_RTC_FORMAT_FLOAT3X4_ROW_MAJOR = 0x9134
_RTC_SCENE_FLAG_ROBUST = 2


def _api():
    """The ctypes library with the scene-level calls this module needs besides accel's, or None."""
    lib = _embree()
    if lib is not None and not hasattr(lib, "_kajiya_instances"):
        vp, size = ctypes.c_void_p, ctypes.c_size_t
        for name, res, args in (("rtcNewScene", vp, [vp]), ("rtcSetSceneFlags", None, [vp, ctypes.c_int]),
                                ("rtcSetGeometryInstancedScenes", None, [vp, vp, size]),
                                ("rtcReleaseScene", None, [vp]), ("rtcGetDeviceError", ctypes.c_int, [vp])):
            getattr(lib, name).restype, getattr(lib, name).argtypes = res, args
        lib._kajiya_instances = True
    return lib


Judged = namedtuple("Judged", "padded corners vertices normals valid n_nonfinite")


def judge(proto):
    """Judged: one prototype's triangles in object space by accel.Accel's rules: padded (V + 1, 3) float32 vertices,
    corners (T', 3) int32 and vertices (T', 3, 3) float32 of the valid ones, their unit normals (T', 3) float64,
    valid (T,) bool, and how many were not finite."""
    positions = np.asarray(proto.positions, np.float64).reshape(-1, 3)
    padded = np.zeros((len(positions) + 1, 3), np.float32)
    with np.errstate(over="ignore", invalid="ignore"):
        padded[:-1] = positions
    finite = np.isfinite(padded[:-1]).all(axis=1)
    padded[:-1][~finite] = 0.0
    tris = np.asarray(proto.triangles, np.int64).reshape(-1, 3)
    n, length, extent, finite_tri = _triangle_geometry(padded[:-1], finite, tris)
    valid = finite_tri & (extent <= FAR_ABSOLUTE) & (length > 0.0)
    corners = np.ascontiguousarray(tris[valid], np.int32)
    return Judged(padded, corners, padded[corners], n[valid] / length[valid][:, None], valid,
                  int(np.count_nonzero(~finite_tri)))


class Instanced:
    """The placed copies of an Accel, in its frame: per prototype its valid triangles (rows base[p] .. base[p+1]
    of the row arrays), per kept copy its prototype and rebased matrix."""

    def __init__(self, placements, origin):
        protos = placements.prototypes
        rows = [judge(p) for p in protos]
        self.blas_input = [(r.padded, r.corners) for r in rows]
        count = np.array([len(r.corners) for r in rows], np.int64)
        self.base = np.concatenate([[0], np.cumsum(count)])                # (P + 1,)
        any_valid = bool(count.sum())
        self.vertices = np.concatenate([r.vertices for r in rows]) if any_valid else np.zeros((0, 3, 3), np.float32)
        self.normals = np.concatenate([r.normals for r in rows]) if any_valid else np.zeros((0, 3))
        valid = [r.valid for r in rows]
        self.material = np.concatenate([p.material_idx[ok] for p, ok in zip(protos, valid)]).astype(np.int64) \
            if any_valid else np.zeros(0, np.int64)                         # (R,) material row per valid triangle
        smooth = any(p.normals is not None for p in protos)
        self.corner_normals = None                                         # (R, 3, 3) object space, or None
        if smooth and any_valid:
            self.corner_normals = np.concatenate([
                p.normals[r.valid] if p.normals is not None else np.repeat(r.normals[:, None], 3, axis=1)
                for p, r in zip(protos, rows)]).astype(np.float64)
        self.uvs = None                                                    # (R, 3, 2), or None
        if any(p.uvs is not None for p in protos) and any_valid:
            self.uvs = np.concatenate([p.uvs[ok] if p.uvs is not None else np.zeros((int(ok.sum()), 3, 2))
                                       for p, ok in zip(protos, valid)]).astype(np.float64)
        self.object_index = np.array([p.object_index for p in protos], np.float64)      # (P,)
        # the copies: finite, invertible, within float32's reach, of a prototype with triangles
        world = placements.world
        linear = world[:, :, :3].astype(np.float64)
        with np.errstate(over="ignore", invalid="ignore"):
            shift = (world[:, :, 3].astype(np.float64) - origin).astype(np.float32)
            finite = np.isfinite(world).all(axis=(1, 2)) & np.isfinite(shift).all(axis=1)
            det = np.linalg.det(np.where(finite[:, None, None], linear, 0.0))
            lo, hi = self._boxes(protos)
            reach = (np.abs(linear) @ (hi - lo)[placements.proto][..., None])[..., 0].max(axis=1)
        has = count[placements.proto] > 0
        far = finite & (reach > FAR_ABSOLUTE)
        keep = finite & ~far & (det != 0.0) & has
        n_tri = np.array([len(p.triangles) for p in protos], np.int64)[placements.proto]
        own_nonfinite = np.array([r.n_nonfinite for r in rows], np.int64)[placements.proto]   # prototypes' own
        self.n_nonfinite = int(n_tri[~finite].sum() + own_nonfinite[keep].sum())    # each triangle counted once
        self.n_far = int(n_tri[far].sum())
        self.far_extent = float(reach[far].max()) if far.any() else 0.0    # m, the largest dropped copy's size
        self.n_dropped = int(n_tri.sum() - count[placements.proto][keep].sum())
        self.n_copies_dropped = int(np.count_nonzero(~keep))
        self.proto = np.ascontiguousarray(placements.proto[keep], np.int64)            # (N',) prototype per copy
        self.xf = np.ascontiguousarray(world[keep], np.float32)                         # (N', 3, 4) rebased
        self.xf[:, :, 3] = shift[keep]
        self.scene_index = np.ascontiguousarray(np.cumsum(count > 0)[self.proto] - 1, np.uint32)  # BVH per copy
        self._lo, self._hi = lo, hi
        self._owned = None

    def _boxes(self, protos):
        """(lo, hi) (P, 3) float64 each prototype's bounding box over its valid triangles (zeros without any)."""
        lo, hi = np.zeros((len(protos), 3)), np.zeros((len(protos), 3))
        for p in range(len(protos)):
            v = self.vertices[self.base[p]:self.base[p + 1]].reshape(-1, 3)
            if len(v):
                lo[p], hi[p] = v.min(axis=0), v.max(axis=0)
        return lo, hi

    def bounds(self):
        """(lo, hi) (3,) float64 a box holding every copy in the accelerator's frame: each copy's box moved as its
        centre M c + t and half extent |M| h (the smallest box around the moved box), two products per copy."""
        centre, half = 0.5 * (self._lo + self._hi)[self.proto], 0.5 * (self._hi - self._lo)[self.proto]
        xf = self.xf.astype(np.float64)
        moved = np.einsum("nij,nj->ni", xf[:, :, :3], centre) + xf[:, :, 3]
        reach = np.einsum("nij,nj->ni", np.abs(xf[:, :, :3]), half)
        return (moved - reach).min(axis=0), (moved + reach).max(axis=0)

    def build(self, padded, corners):
        """(RTCScene handle, build thread) of the top-level scene: the scene's own triangles (padded vertices,
        corners: as accel's) and the instance array over one BVH per prototype with triangles; (None, None) when
        there is nothing to trace. The build runs on its own thread (ctypes releases the GIL)."""
        lib = _api()
        device = rtc.EmbreeDevice()
        dev = ctypes.c_void_p.from_address(id(device) + _HANDLE_OFFSET).value
        held = [device, padded, corners, self.xf, self.scene_index]
        top = lib.rtcNewScene(dev)
        lib.rtcSetSceneFlags(top, _RTC_SCENE_FLAG_ROBUST)
        scenes = []
        if len(corners):
            _attach(lib, top, _triangles(lib, dev, padded, corners))
        for v, c in self.blas_input:
            if len(c):
                scene = lib.rtcNewScene(dev)
                lib.rtcSetSceneFlags(scene, _RTC_SCENE_FLAG_ROBUST)
                _attach(lib, scene, _triangles(lib, dev, v, c))
                scenes.append(scene)
                held += [v, c]
        array = None
        if len(self.proto) and scenes:
            array = lib.rtcNewGeometry(dev, _RTC_GEOMETRY_TYPE_INSTANCE_ARRAY)
            if not array:
                raise RuntimeError(f"this Embree has no instance arrays (error {lib.rtcGetDeviceError(dev)}): "
                                   "placed copies cannot be traced as instances")
            table = (ctypes.c_void_p * len(scenes))(*scenes)
            held.append(table)
            lib.rtcSetGeometryInstancedScenes(array, table, len(scenes))
            lib.rtcSetSharedGeometryBuffer(array, _RTC_BUFFER_TYPE_INDEX, 0, _RTC_FORMAT_UINT,
                                           self.scene_index.ctypes.data, 0, 4, len(self.proto))
            lib.rtcSetSharedGeometryBuffer(array, _RTC_BUFFER_TYPE_TRANSFORM, 0, _RTC_FORMAT_FLOAT3X4_ROW_MAJOR,
                                           self.xf.ctypes.data, 0, 48, len(self.proto))
        self._owned = _Owned(lib, top, scenes, held)
        if array is None and not len(corners):
            return None, None
        build = _BuildInstances(lib, dev, top, scenes, array, self._owned)
        build.start()
        return top, build


def _attach(lib, scene, geom):
    """Attach a geometry to a scene and drop our reference (the scene holds it)."""
    lib.rtcAttachGeometry(scene, geom)
    lib.rtcReleaseGeometry(geom)


def _triangles(lib, dev, padded, corners):
    """A committed triangle geometry over shared buffers (padded (V + 1, 3) float32, corners (T', 3) int32)."""
    geom = lib.rtcNewGeometry(dev, _RTC_GEOMETRY_TYPE_TRIANGLE)
    lib.rtcSetSharedGeometryBuffer(geom, _RTC_BUFFER_TYPE_VERTEX, 0, _RTC_FORMAT_FLOAT3, padded.ctypes.data, 0, 12,
                                   len(padded) - 1)
    lib.rtcSetSharedGeometryBuffer(geom, _RTC_BUFFER_TYPE_INDEX, 0, _RTC_FORMAT_UINT3, corners.ctypes.data, 0, 12,
                                   len(corners))
    lib.rtcCommitGeometry(geom)
    return geom


class _Owned:
    """The Embree scenes of one Instanced and the buffers they share, released together once nothing traces."""

    def __init__(self, lib, top, scenes, keep):
        self.lib, self.top, self.scenes, self.keep = lib, top, scenes, keep
        self.build = None

    def __del__(self):
        if self.build is not None:
            self.build.join()
        for scene in [self.top] + self.scenes:
            self.lib.rtcReleaseScene(scene)


class _BuildInstances(threading.Thread):
    """Commit the prototypes' BVHs, then the instance array, then the top-level scene (Embree's order)."""

    def __init__(self, lib, dev, top, scenes, array, owned):
        super().__init__(daemon=True)
        self.lib, self.dev, self.top, self.scenes, self.array, self.error = lib, dev, top, scenes, array, None
        owned.build = self

    def run(self):
        try:
            for scene in self.scenes:
                self.lib.rtcCommitScene(scene)
            if self.array is not None:
                self.lib.rtcCommitGeometry(self.array)
                _attach(self.lib, self.top, self.array)
            self.lib.rtcCommitScene(self.top)
            code = self.lib.rtcGetDeviceError(self.dev)        # (ctypes raises nothing for Embree's errors)
            if code:
                self.error = RuntimeError(f"Embree failed to build the placed copies (RTCError {code})")
        except Exception as exc:      # reported by Accel.finish()
            self.error = exc
