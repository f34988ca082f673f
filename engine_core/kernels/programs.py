"""Shader programs in the compiled backend: the NumPy node programs evaluated at a bounce's textured hits, their
values handed to the compiled stages as per-hit material rows.

Between the closest-hit query and the compiled ``shade`` stage, the hits on materials with a shader program
(textures, normal maps, procedural colours) are expanded into a SurfaceInteraction and their programs run over them
(integrators/shading.shader_values, the NumPy core's own code: one loop over materials, never over hits). The values
become ``HitValues``:

    slot      (live,) int64: the hit's row in ``params`` and ``normal``, -1 where the material's row holds
    params    (K, N_PARAMS) float64: the material row with the program's fields written over it (bsdf_record's
              columns), read by bsdf.setup_row as the material table's rows are
    normal    (K, 3) the program's unit world-space shading normal (a normal or bump map), where it sets one: the
              hit is then shaded as a smooth-shaded one, with the bump shadowing term on its diffuse lobe
    coat_normal  (K, 3) the program's Coat Normal (unit, world), where it sets one: the coat lobe's own frame
    emission  (K, 3) the program's emitted radiance Le (W sr⁻¹ m⁻²), where it sets one

The surface point, normals and barycentrics come from geometry.surface_interaction on the same Embree answers the
compiled stage reads, so a program sees what it sees in the NumPy core and the two backends shade the same values.
Paths carry what some programs read: ray cones (the Bump node) and the ray state (the Light Path node), kept by the
compiled stages as integrators/ray_state.py keeps them. Textured emitters' light points (the light table draws
them by their programs' tabulated values, kernels/lights_mesh.py) get their radiance from the same NumPy programs,
run by the wave loop between ``shade`` and ``shadows`` (kernels/path.py, LightTable.emitter_radiance).
"""
from collections import namedtuple

import numpy as np

from .. import geometry
from ..integrators import ray_state, shading
from .bsdf_record import COLUMNS, N_PARAMS

HitValues = namedtuple("HitValues", "active slot params normal has_normal coat_normal has_coat_normal emission "
                                     "has_emission")

# the program outputs these stages take: the material table's columns, the shading and coat normals, the emission
FIELDS = {name: (col, width) for name, col, width in COLUMNS}
TAKEN = frozenset(FIELDS) | {"normal", "coat_normal", "emission"}


def none():
    """The HitValues of a bounce without textured hits (every hit reads its material's row)."""
    return HitValues(active=False, slot=np.zeros(0, np.int64), params=np.zeros((1, N_PARAMS)),
                     normal=np.zeros((1, 3)), has_normal=False, coat_normal=np.zeros((1, 3)), has_coat_normal=False,
                     emission=np.zeros((1, 3)), has_emission=False)


def unsupported(prepared):
    """What the scene's shader programs ask for that these stages do not take, as one line, or None."""
    programs = [p for p in prepared.materials.programs or [] if p is not None]
    if not programs:
        return None
    outputs = set().union(*(p.outputs for p in programs))
    other = sorted(outputs - TAKEN)
    if other:
        return f"shader programs setting {', '.join(other)}"
    return None


RAY_FIELDS = ("flags",) + ray_state.COUNTERS      # a path's ray state (the Light Path node), Paths.ray_<name>


def ray_state_of(paths, slots):
    """The ray state (integrators/ray_state.py) of the paths in ``slots``, from Paths.ray_<name>."""
    return {name: getattr(paths, f"ray_{name}")[slots] for name in RAY_FIELDS}


def hit_values(prepared, params, paths, live, hits, footprint=None, light_path=False):
    """The HitValues of one bounce: ``paths`` (kernels.path.Paths) whose first ``live`` rays were traced to
    ``hits`` (accel.Hits); ``params`` the MaterialTable.params the rows start from; ``footprint`` (live,) the rays'
    cone widths at the hits (m) where a program reads them, else None; ``light_path``: the programs read the
    rays' kind and depths (their state, with the length from the last scattering vertex)."""
    prim = hits.prim
    hit = np.flatnonzero(prim >= 0)
    if len(hit) == 0:
        return none()
    tri = prepared.accel.tri_idx[prim[hit]]
    slots = hit[prepared.textured[prepared.material_idx[tri]]]
    if len(slots) == 0:
        return none()
    sub = hits.take(slots)
    d = paths.d[slots]
    si = geometry.surface_interaction(prepared.accel, sub, d, prepared.material_idx, prepared.corner_normals)
    if footprint is not None:
        si.footprint = footprint[slots]
    if light_path:
        si.ray_state = ray_state.at_hits(ray_state_of(paths, slots), paths.mis_t[slots] + hits.t[slots])
    values = shading.shader_values(prepared, si) or {}
    rows = np.ascontiguousarray(params[si.material])
    for name, value in values.items():
        if name in FIELDS:
            col, width = FIELDS[name]
            rows[:, col:col + width] = np.asarray(value, np.float64).reshape(len(slots), width)
    slot = np.full(live, -1, np.int64)
    slot[slots] = np.arange(len(slots))
    has_normal = "normal" in values
    normal = np.ascontiguousarray(values["normal"], np.float64) if has_normal else np.zeros((1, 3))
    has_coat_normal = "coat_normal" in values
    coat_normal = np.ascontiguousarray(values["coat_normal"], np.float64) if has_coat_normal else np.zeros((1, 3))
    has_emission = "emission" in values
    emission = np.ascontiguousarray(values["emission"], np.float64) if has_emission else np.zeros((1, 3))
    return HitValues(active=True, slot=slot, params=rows, normal=normal, has_normal=has_normal,
                     coat_normal=coat_normal, has_coat_normal=has_coat_normal, emission=emission,
                     has_emission=has_emission)
