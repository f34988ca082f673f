"""The packed layout of Blender lights for the compiled kernels: one float64 row per light, columns named here.

Few arrays on purpose: a compiled call that receives a record of arrays counts a reference on each of them, so
the light table is a handful of arrays (kernels/lights.py LightArrays) and the kind modules receive only the
(K, N_COLUMNS) matrix ``L`` and a row index k.
"""
from .jit import kernel

KIND = 0            # light_set kind code: POINT 0, SPOT 1, SUN 2, AREA 3
POSITION = 1        # 3: position, m (rebased frame)
FRAME = 4           # 9: frame[i, j] at FRAME + 3 i + j; columns = the light's local x, y, z (world directions)
LOCAL_FROM_WORLD = 13   # 9: the inverse object matrix, row-major
LE = 22             # 3: I, L or E (light_set.LightSet.Le)
RADIUS = 25
SOFT_FALLOFF = 26   # 1.0 / 0.0
SPOT_COS_HALF = 27
SPOT_SMOOTH = 28    # inf for a hard edge
SUN_HALF_ANGLE = 29
ELLIPSE = 30        # 1.0 for disk and ellipse area lights
SIZE_U = 31
SIZE_V = 32
AREA = 33           # m^2
SPREAD = 34
CAST_SHADOW = 35
VISIBLE_CAMERA = 36
USE_MIS = 37
P_LIGHT = 38        # its selection probability in the table
N_COLUMNS = 39


@kernel
def col3(L, k, col):
    """Three consecutive columns of row k as a tuple."""
    return (L[k, col], L[k, col + 1], L[k, col + 2])


@kernel
def frame_axis(L, k, j):
    """Column j of light k's frame (0: local x, 1: local y, 2: local z)."""
    return (L[k, FRAME + j], L[k, FRAME + 3 + j], L[k, FRAME + 6 + j])


@kernel
def local_from_world(L, k, w):
    """The inverse object matrix of light k applied to w."""
    m = LOCAL_FROM_WORLD
    return (L[k, m] * w[0] + L[k, m + 1] * w[1] + L[k, m + 2] * w[2],
            L[k, m + 3] * w[0] + L[k, m + 4] * w[1] + L[k, m + 5] * w[2],
            L[k, m + 6] * w[0] + L[k, m + 7] * w[1] + L[k, m + 8] * w[2])
