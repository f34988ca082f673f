"""Records of arrays whose first axis is the ray count N (never one object per ray).

Every record is a dataclass deriving from Record: ``take(idx)`` keeps the rows ``idx`` (an index array or a mask) of
each array field at once, so a stage compacts a whole record, never its arrays one by one.
"""
from dataclasses import dataclass, fields

import numpy as np

from .vec import take


def take_rows(value, idx):
    """The rows ``idx`` of one field: arrays along their first axis, dicts of arrays key by key, a nested Record by
    its own ``take``; None and per-record constants (ints, tuples) as they are."""
    if isinstance(value, np.ndarray):
        return take(value, idx)
    if isinstance(value, Record):
        return value.take(idx)
    if isinstance(value, dict):
        return {k: take_rows(v, idx) for k, v in value.items()}
    return value


class Record:
    """A record of arrays whose first axis is the row (a ray, a path, a vertex)."""

    def take(self, idx):
        """The record of the rows ``idx`` (every array field compacted together; other fields shared)."""
        out = object.__new__(type(self))
        for f in fields(self):
            object.__setattr__(out, f.name, take_rows(getattr(self, f.name), idx))
        return out


@dataclass
class Hits(Record):
    """Result of a closest-hit query."""
    t: np.ndarray     # (N,) float32, ray parameter of the hit (meters when |d| = 1); undefined on a miss
    prim: np.ndarray  # (N,) int64, Embree primitive id, -1 on a miss
    u: np.ndarray     # (N,) float32, barycentric weight of vertex 1
    v: np.ndarray     # (N,) float32, barycentric weight of vertex 2

    @staticmethod
    def misses(n):
        return Hits(t=np.full(n, np.inf, np.float32), prim=np.full(n, -1, np.int64),
                    u=np.zeros(n, np.float32), v=np.zeros(n, np.float32))

    @property
    def hit(self):
        return self.prim >= 0


@dataclass
class SurfaceInteraction(Record):
    """A path vertex on a surface, in the accelerator's rebased frame."""
    p: np.ndarray         # (N, 3) float64, hit point from barycentrics
    p_error: np.ndarray   # (N, 3) float64, conservative bound on |p - p_exact| per component
    ng: np.ndarray        # (N, 3) float64, unit geometric normal turned toward wo (surfaces are two-sided)
    ns: np.ndarray        # (N, 3) float64, unit shading normal (interpolated corner normals), on ng's side
    front: np.ndarray     # (N,) bool, wo is on the side the triangle's winding faces (outside of a closed mesh)
    wo: np.ndarray        # (N, 3) float64, unit direction toward the previous vertex
    material: np.ndarray  # (N,) int64, material row
    prim: np.ndarray      # (N,) int64, scene triangle index
    offset: np.ndarray = None  # (N, 3) float64, push off the surface along ng for spawned rays (geometry.py)
    b1: np.ndarray = None      # (N,) float32, barycentric weight of the triangle's corner 1 (Embree's u)
    b2: np.ndarray = None      # (N,) float32, barycentric weight of corner 2 (Embree's v)
    values: dict = None        # per-hit shader-program values {Materials field or "normal": (N,) / (N, 3)}, or None
    footprint: np.ndarray = None  # (N,) float64 m, the ray cone's width at the hit (Cycles' compact dP), or None
    ray_state: dict = None        # what the ray is, for the Light Path node (integrators/ray_state.py), or None

