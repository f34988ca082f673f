"""The per-row scratch record of the compiled Principled BSDF (one row of principled.BSDFRecord) and the material
table the compiled functions read (scene.Materials and the lobes the scene keeps as one (M, N_PARAMS) matrix).

A record is a float64 array of REC_SIZE: the offsets below name its fields, as BSDFRecord names its columns.
Vectors take three slots (x, y, z or r, g, b); flags are 0.0 / 1.0.
"""
from collections import namedtuple

import numpy as np

from ..bsdfs.principled import LOBES
from .bsdf_microfacet import ndot
from .jit import kernel

DIFFUSE, SPECULAR, METAL, GLASS, TRANSPARENT, COAT, SHEEN = range(7)
LUMINANCE = (0.2126, 0.7152, 0.0722)      # vec.LUMINANCE

# record offsets: the frame (world s, t, n; flip = +1 outside, -1 inside; local wo)
S, T, N, FLIP, WO = 0, 3, 6, 9, 10
DIFFUSE_W = 13                                              # diffuse weight after the layers above it
SPEC, SPEC_ALPHA, SPEC_ETA, SPEC_SCALE = 16, 19, 20, 21     # specular layer tint, alpha, eta, Multiscatter scale
METAL_F0, METAL_F90, METAL_ALPHA, METAL_SCALE = 24, 27, 30, 31
GLASS_W, GLASS_SCALE, GLASS_ALPHA, GLASS_ETA = 34, 37, 38, 39   # tint x 1 / E_glass, that scale, alpha, eta
TRANSPARENT_W = 40
COAT_W, COAT_ALPHA, COAT_ETA, COAT_SCALE = 43, 46, 47, 48
SHEEN_W, SHEEN_A, SHEEN_B = 51, 54, 55                      # weight x tint x A(cos θo), the LTC's a and b
P = 56                                                      # 7 lobe selection probabilities
ND = 63                                                     # local diffuse normal, exactly (0, 0, 1) unless split
ACTIVE = 66                                                 # 7 flags: the lobe kinds the scene keeps
SMOOTH, BUMP_CORRECTION = 73, 76   # local interpolated normal where a normal map moved the diffuse lobe's (else 0, 0,
                                   # 0) and the material's Bump Map Correction: the bump shadowing term
NC = 77                            # local normal of the coat lobe (Coat Normal), exactly (0, 0, 1) unless its own
REC_SIZE = 80

# MaterialTable.params columns: one row per material, scene.Materials' fields (flags 0.0 / 1.0: multiscatter,
# sheen_layer, lambertian = shading.lambertian_materials), the 7 lobe kinds the scene keeps (the same in every row)
# and the Bump Map Correction. A shader program's per-hit values are rows of the same layout (kernels/programs.py).
M_ALBEDO = 0
M_SPEC_TINT, M_SPEC_ALPHA, M_SPEC_ETA, M_SPEC_MS = 3, 6, 7, 8
M_METAL_F0, M_METAL_F90, M_METAL_ALPHA, M_METAL_MS = 9, 12, 15, 16
M_GLASS_TINT, M_GLASS_ALPHA, M_GLASS_ETA, M_GLASS_MS = 17, 20, 21, 22
M_TRANSPARENT = 23
M_COAT, M_COAT_TINT, M_COAT_ALPHA, M_COAT_ETA, M_COAT_MS = 26, 29, 32, 33, 34
M_SHEEN, M_SHEEN_ROUGHNESS, M_SHEEN_LAYER = 35, 38, 39
M_LAMBERTIAN = 40
M_ACTIVE = 41
M_BUMP_CORRECTION = 48
N_PARAMS = 49

COLUMNS = (("albedo", M_ALBEDO, 3), ("specular_tint", M_SPEC_TINT, 3), ("specular_alpha", M_SPEC_ALPHA, 1),
            ("specular_eta", M_SPEC_ETA, 1), ("specular_multiscatter", M_SPEC_MS, 1), ("metal_f0", M_METAL_F0, 3),
            ("metal_f90", M_METAL_F90, 3), ("metal_alpha", M_METAL_ALPHA, 1),
            ("metal_multiscatter", M_METAL_MS, 1), ("glass_tint", M_GLASS_TINT, 3),
            ("glass_alpha", M_GLASS_ALPHA, 1), ("glass_eta", M_GLASS_ETA, 1), ("glass_multiscatter", M_GLASS_MS, 1),
            ("transparent", M_TRANSPARENT, 3), ("coat", M_COAT, 3), ("coat_tint", M_COAT_TINT, 3),
            ("coat_alpha", M_COAT_ALPHA, 1), ("coat_eta", M_COAT_ETA, 1), ("coat_multiscatter", M_COAT_MS, 1),
            ("sheen", M_SHEEN, 3), ("sheen_roughness", M_SHEEN_ROUGHNESS, 1), ("sheen_layer", M_SHEEN_LAYER, 1))

# What the compiled BSDF reads: one (M, N_PARAMS) float64 matrix. One array on purpose: a compiled call that
# receives a record of arrays counts a reference on each of them (kernels/jit.py), and setup is called per hit.
# The albedo and sheen tables are not in it: bsdf_tables compiles them in as constants.
MaterialTable = namedtuple("MaterialTable", ("params",))


def pack_materials(materials, active_lobes, lambertian):
    """The MaterialTable of scene.Materials ``materials`` (one row per material), ``active_lobes`` (principled lobe
    indices the scene keeps) and ``lambertian`` (M,) bool (shading.lambertian_materials)."""
    n = len(np.asarray(materials.albedo))
    params = np.zeros((n, N_PARAMS), np.float64)
    for name, col, width in COLUMNS:
        params[:, col:col + width] = np.asarray(getattr(materials, name), np.float64).reshape(n, width)
    params[:, M_LAMBERTIAN] = np.asarray(lambertian, np.bool_).reshape(n)
    active = np.zeros(len(LOBES), np.bool_)
    active[list(active_lobes)] = True
    params[:, M_ACTIVE:M_ACTIVE + len(LOBES)] = active
    params[:, M_BUMP_CORRECTION] = np.asarray(materials.bump_correction, np.float64).reshape(n)
    return MaterialTable(params)


@kernel
def get3(rec, k):
    """rec[k:k + 3] as a 3-tuple."""
    return (rec[k], rec[k + 1], rec[k + 2])


@kernel
def put3(rec, k, v):
    """rec[k:k + 3] = v."""
    rec[k] = v[0]
    rec[k + 1] = v[1]
    rec[k + 2] = v[2]


@kernel
def row3(params, m, col):
    """params[m, col:col + 3] as a 3-tuple."""
    return (params[m, col], params[m, col + 1], params[m, col + 2])


@kernel
def is_active(rec, j):
    return rec[ACTIVE + j] != 0.0


@kernel
def diffuse_only(rec):
    """The scene keeps only the diffuse lobe (principled's ``rec.active == (DIFFUSE,)`` fast paths)."""
    if not is_active(rec, DIFFUSE):
        return False
    for j in range(1, 7):
        if is_active(rec, j):
            return False
    return True


@kernel
def split(rec):
    """The diffuse lobe has its own (unbent) normal at this row."""
    return rec[ND + 2] != 1.0


@kernel
def mapped(rec):
    """A normal map moved the diffuse lobe's normal off the interpolated one here: the bump shadowing term applies."""
    return rec[SMOOTH] != 0.0 or rec[SMOOTH + 1] != 0.0 or rec[SMOOTH + 2] != 0.0


@kernel
def coat_split(rec):
    """The coat lobe has its own normal (a Coat Normal input) at this row."""
    return rec[NC + 2] != 1.0


@kernel
def luminance(c):
    return c[0] * LUMINANCE[0] + c[1] * LUMINANCE[1] + c[2] * LUMINANCE[2]


@kernel
def to_local(rec, w):
    """World w in the record's frame (s, t, n)."""
    s, t, n = get3(rec, S), get3(rec, T), get3(rec, N)
    return ndot(w, s), ndot(w, t), ndot(w, n)


@kernel
def to_world(rec, w):
    """Local w in world space: w_x s + w_y t + w_z n."""
    s, t, n = get3(rec, S), get3(rec, T), get3(rec, N)
    return (w[0] * s[0] + w[1] * t[0] + w[2] * n[0], w[0] * s[1] + w[1] * t[1] + w[2] * n[1],
            w[0] * s[2] + w[1] * t[2] + w[2] * n[2])
