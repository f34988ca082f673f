"""Warps of the unit square (sampling/warps.py) per row, shared by the BSDF and light kernels."""
import math

from .jit import kernel


@kernel
def concentric_disk(u0, u1):
    """Shirley-Chiu concentric map of (u0, u1) in [0, 1)² to the unit disk (warps.sample_concentric_disk)."""
    ax, ay = 2.0 * u0 - 1.0, 2.0 * u1 - 1.0
    if ax == 0.0 and ay == 0.0:
        return 0.0, 0.0
    if abs(ax) > abs(ay):
        r, theta = ax, (math.pi / 4.0) * (ay / ax)
    else:
        r, theta = ay, (math.pi / 2.0) - (math.pi / 4.0) * (ax / ay)
    return r * math.cos(theta), r * math.sin(theta)
