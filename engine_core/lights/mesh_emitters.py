"""Emissive triangles as area lights: chosen with probability proportional to power, then uniformly by area.

A triangle j of area A_j with (two-sided) radiance Le_j emits power 2 pi A_j lum(Le_j); it is picked with
P_j = A_j lum(Le_j) / sum_k A_k lum(Le_k), then a point y is drawn uniformly on it, so the pdf of y per unit area is
P_j / A_j. The solid-angle pdf seen from x is  p(w) = (P_j / A_j) r^2 / |cos theta_y|.
"""
from dataclasses import dataclass

import numpy as np

from ..vec import dot, take

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])   # Rec.709 weights for the selection only (any positive works)


@dataclass
class EmitterTable:
    prim: np.ndarray        # (E,) int64, accelerator primitive of each emitter
    cdf: np.ndarray         # (E,) float64, inclusive CDF of the selection probabilities, cdf[-1] == 1
    pdf_area: np.ndarray    # (T',) float64 per accelerator primitive: P_j / A_j (0 for non-emitters)
    radiance: np.ndarray = None  # (T', 3) float64 per accelerator primitive: emitted radiance Le
    total_weight: float = 0.0    # sum_j A_j lum(Le_j), the group's selection weight (x 2 pi = its power)
    vertices: np.ndarray = None  # (E, 3, 3) float64 corners of each emitter (the accelerator's float32 values)

    @property
    def empty(self):
        return len(self.prim) == 0


def build(accel, material_idx, emission):
    """The emitter table over the accelerator's primitives; emission (M, 3) radiance per material."""
    n_prim = len(accel.tri_idx)
    if n_prim == 0:
        return EmitterTable(np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.zeros((0, 3)))
    if not np.any(np.asarray(emission) > 0.0):
        # no material emits (emission >= 0): every lum below is 0 and the table empty, so skip the per-primitive
        # arrays (an empty table's pdf_area and radiance are never read; zeros cost no memory until touched)
        return EmitterTable(np.zeros(0, np.int64), np.zeros(0), np.zeros(n_prim), np.zeros((n_prim, 3)))
    Le = np.take(emission, np.take(material_idx, accel.tri_idx), axis=0)     # (T', 3)
    lum = Le @ LUMINANCE
    candidates = np.flatnonzero(lum > 0.0)            # only emissive primitives need an area (big scenes: few)
    v = accel.vertices[candidates].astype(np.float64)
    area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    weight = area * lum[candidates]
    ok = np.isfinite(weight) & (weight > 0.0)
    prim, area, weight, v = candidates[ok], area[ok], weight[ok], v[ok]
    pdf_area = np.zeros(n_prim)
    if len(prim) == 0:
        return EmitterTable(prim, np.zeros(0), pdf_area, Le)
    total = weight.sum()
    cdf = np.cumsum(weight) / total
    cdf[-1] = 1.0
    pdf_area[prim] = (weight / total) / area
    return EmitterTable(prim, cdf, pdf_area, Le, float(total), v)


def sample(table, accel, u_select, u_point):
    """Pick emitter points: returns (prim (N,), y (N, 3) float64, n_y (N, 3) unit normal, pdf_area (N,)).

    u_select: (N,) uniform; u_point: (N, 2) uniform; the point is uniform on the triangle (square-root warp).
    """
    j = np.minimum(np.searchsorted(table.cdf, u_select, side="right"), len(table.cdf) - 1)
    prim = table.prim[j]
    v = take(table.vertices, j)
    su = np.sqrt(u_point[:, 0].astype(np.float64))[:, None]
    b1 = 1.0 - su
    b2 = u_point[:, 1].astype(np.float64)[:, None] * su
    y = v[:, 0] * (1.0 - b1 - b2) + v[:, 1] * b1 + v[:, 2] * b2
    return prim, y, take(accel.normals, prim), table.pdf_area[prim]


def solid_angle_pdf(pdf_area, dist2, n_y, wi):
    """Convert an area pdf at y to solid angle at x: pdf_area r^2 / |cos theta_y| (0 where cos = 0)."""
    cos_y = np.abs(dot(n_y, wi))
    return np.where(cos_y > 0.0, pdf_area * dist2 / np.where(cos_y > 0.0, cos_y, 1.0), 0.0)
