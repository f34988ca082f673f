"""Records of arrays whose first axis is the ray count N (never one object per ray)."""
from dataclasses import dataclass

import numpy as np

from .vec import take


@dataclass
class Hits:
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

    def take(self, idx):
        """The rows ``idx`` (a mask or index array) as a new Hits."""
        return Hits(t=take(self.t, idx), prim=take(self.prim, idx), u=take(self.u, idx), v=take(self.v, idx))


@dataclass
class SurfaceInteraction:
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

    def take(self, idx):
        def part(value):
            if isinstance(value, dict):
                return {k: take(v, idx) for k, v in value.items()}
            return None if value is None else take(value, idx)
        return SurfaceInteraction(**{name: part(value) for name, value in self.__dict__.items()})
