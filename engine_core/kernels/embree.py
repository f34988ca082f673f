"""Embree's single-ray queries called from compiled code: rtcIntersect1 and rtcOccluded1 on the scene embreex built.

The compiled stages can trace their own rays, one at a time, inside their loop over a wave's paths (stages.bounce):
no Python between the closest-hit query, the shading and the shadow rays of a bounce, no arrays of rays handed to
embreex and back, and the GIL released for the whole bounce. The queries are the ones embreex's run() makes (the
same library, the same scene handle, the same ray: tnear 0, mask all ones, time 0, flags 0), so the hits are the
same bit for bit (tests/core/test_kernels_embree.py).

The functions are bound by name (numba ExternalFunction): libembree4, as embreex ships it, is loaded into LLVM's
symbol table when this module is imported, so compiled kernels that call them can be cached like any other. Where
the library or the scene handle cannot be found (an embreex of another layout), ``AVAILABLE`` is False and the
stages trace through embreex's run() as before (kernels/path.py).

A ray and its hit live in a scratch RTCRayHit (``scratch()``: 128 bytes, 64-byte aligned, one per thread), seen as
float32 and as uint32 words: the ray's org 0-2, tnear 3, dir 4-6, time 7, tfar 8, mask 9, id 10, flags 11; the
hit's Ng 12-14, u 15, v 16, primID 17, geomID 18, instID 19 (instPrimID 20 when Embree has instance arrays).
"""
import numpy as np

from ..accel import embree_library
from .jit import step

_INVALID = 0xFFFFFFFF
SCRATCH_WORDS = 32


def _load():
    path = embree_library()
    if path is None:
        return False
    try:
        from llvmlite import binding
        binding.load_library_permanently(path)
        return binding.address_of_symbol("rtcIntersect1") is not None
    except (OSError, RuntimeError, AttributeError):
        return False


AVAILABLE = _load()

if AVAILABLE:
    from numba import types
    # void rtcIntersect1(RTCScene, RTCRayHit*, RTCIntersectArguments*); void rtcOccluded1(RTCScene, RTCRay*, ...):
    # pointers as pointer-sized integers (the same registers on x86-64 and arm64)
    _intersect1 = types.ExternalFunction("rtcIntersect1", types.void(types.intp, types.intp, types.intp))
    _occluded1 = types.ExternalFunction("rtcOccluded1", types.void(types.intp, types.intp, types.intp))
else:
    _intersect1 = _occluded1 = None


def scene_handle(accel):
    """The RTCScene of an accel.Accel (its embreex scene's handle, after the build), or None."""
    return getattr(accel, "handle", None) if AVAILABLE else None


def scratch():
    """(f32, u32, address): one thread's RTCRayHit, 64-byte aligned, as float32 and uint32 views."""
    raw = np.zeros(SCRATCH_WORDS + 16, np.float32)
    offset = (-raw.ctypes.data % 64) // 4
    f32 = raw[offset:offset + SCRATCH_WORDS]
    return f32, f32.view(np.uint32), f32.ctypes.data


@step
def _ray(f32, u32, o, d, t_max):
    f32[0], f32[1], f32[2], f32[3] = o[0], o[1], o[2], 0.0
    f32[4], f32[5], f32[6], f32[7] = d[0], d[1], d[2], 0.0
    f32[8] = t_max
    u32[9], u32[10], u32[11] = _INVALID, 0, 0


@step
def intersect(scene, f32, u32, address, o, d, t_max):
    """The closest hit of the ray o + t d, t in [0, t_max] (float32 3-tuples and float32, the accelerator's frame):
    (prim (-1: none), t, u, v) as accel.Accel.intersect gives them (t = t_max on a miss)."""
    _ray(f32, u32, o, d, t_max)
    u32[17], u32[18], u32[19] = _INVALID, _INVALID, _INVALID
    _intersect1(scene, address, 0)
    p = u32[17]
    prim = -1 if p == _INVALID else np.int64(p)
    return prim, f32[8], f32[15], f32[16]


@step
def copy_of(u32):
    """The placed copy the last ``intersect`` hit (RTCHit.instPrimID: its row in the instance array), or -1 for
    the scene's own triangles (instID invalid: no instance on the way)."""
    return np.int64(-1) if u32[19] == _INVALID else np.int64(u32[20])


@step
def occluded(scene, f32, u32, address, o, d, t_max):
    """Whether anything blocks o + t d for t in [0, t_max] (accel.Accel.occluded)."""
    _ray(f32, u32, o, d, t_max)
    _occluded1(scene, address, 0)
    return f32[8] < 0.0

