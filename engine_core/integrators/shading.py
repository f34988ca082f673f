"""Which shading normal each vertex's BSDF is built on: the integrator's half of the shading-normal treatment.

An interpolated (smooth) normal ns is not the facet's normal ng, so a vertex can see wo above the facet but below
ns, and a lobe's mirror direction can point into the facet. Cycles treats the two kinds of lobe differently, and
so does Kajiya, to match it:

    glossy, metal, glass  the normal is bent until the mirror direction of wo clears the facet
                          (principled.valid_reflection_normal; Cycles' ensure_valid_specular_reflection), or
                          smooth mirror and glass spheres get black rims
    Lambert               the interpolated ns itself, whatever wo: Cycles' diffuse closure keeps N and its
                          value is max(N . wi, 0) / pi for every wo (kernel/closure/bsdf_diffuse.h); the
                          directions below ng that ns sees are removed by the integrator (consistent_side)

Bending a Lambertian normal toward wo instead brightened the far side of a smooth 90° edge (two quads, one
smoothing group, a diffuse material: the image mean was 1.07 to 1.8 x Cycles' where the camera looks against the
tilt of the normals, and 0.997 where only indirect rays do), and testing wo against ns blacked out the pixels
beyond the shading terminator (tests/addon/test_smooth_normals.py).

A material with a Lambertian lobe and a glossy one (the Principled BSDF's specular layer) gets both: the record's
frame is the bent normal (the glossy lobes'), and where bending moved it the diffuse lobe keeps the interpolated
one (principled.BSDFRecord.nd: its own cosine and sampling, and the side test of its directions).
"""
import numpy as np

from ..bsdfs import principled
from ..nodes import HitContext
from ..scene import Materials
from ..vec import dot, normalize, take


def lambertian_materials(materials):
    """(M,) bool: the materials whose only lobe is Lambert's (no glossy, metal, glass or transparent weight;
    Materials.lobe_counts decides, so a lobe kind added there is counted here). Black and emission-only
    materials count as Lambertian: their BSDF reflects nothing whatever the normal."""
    rows = range(len(materials.albedo))
    return np.array([sum(n for kind, n in materials.lobe_counts([m]).items() if kind != "diffuse") == 0
                     for m in rows], bool)


def shader_values(scene, si):
    """Per-hit values of the fields the hits' shader programs set ({field: (N,) or (N, 3)}), with the rows'
    constants at hits of untextured materials; None when no hit's material has a program (nothing changes).

    Each textured material's program runs once over its hits (nodes/program.py): a loop over materials, never over
    hits. The values are held to the rows' ranges (Materials.clean); a ``normal`` is unit length (world space).
    """
    programs = scene.materials.programs
    if not programs:
        return None
    textured = scene.textured[si.material]
    if not textured.any():
        return None
    values = {}
    for row in np.unique(si.material[textured]):
        rows = np.flatnonzero(si.material == row)
        for name, value in programs[row].run(HitContext(scene, si, rows)).items():
            if name not in values:
                values[name] = (si.ns.copy() if name in NORMALS
                                else take(getattr(scene.materials, name), si.material))
            values[name][rows] = normalize(value) if name in NORMALS else Materials.clean(name, value)
    for name in NORMALS:                   # a zero-length normal (a degenerate map) keeps the mesh's own
        if name in values:
            bad = ~(dot(values[name], values[name]) > 0.0)
            values[name][bad] = si.ns[bad]
    return values


NORMALS = ("normal", "coat_normal")      # program outputs that are unit world-space normals, not Materials fields


def prepare_bsdf(scene, si):
    """The principled.BSDFRecord at each vertex of ``si``, built on the normal its material's lobes need.

    Flat shading (no corner normals): ns = ng, nothing to bend (the record of principled.prepare as it is).
    Smooth shading: rows of materials with a non-Lambertian lobe get ns bent by valid_reflection_normal (as
    principled.prepare(ng=...) does); rows of purely Lambertian materials keep the interpolated ns, and where wo is
    at or below it (the viewer past the shading terminator, still above the facet) the record is handed wo = ns:
    Lambert's f = rho / pi is the same for every wo, so only the record's test of wo's side changes, a test that
    Cycles' diffuse closure does not make. si.wo itself is untouched (MIS and the passes read it). A shader
    program's ``normal`` (normal and bump maps) replaces the interpolated ns and is treated the same way.
    """
    m, active, values = scene.materials, scene.active_lobes, si.values
    ns, smooth = si.ns, None
    nc = None if values is None else values.get("coat_normal")
    if values is not None and "normal" in values:
        ns, smooth = values["normal"], si.ns
    elif scene.corner_normals is None:
        return principled.prepare(m, si.material, si.ns, si.wo, si.front, active, values=values, nc=nc)
    lambert = scene.lambertian[si.material]
    if not lambert.any():                   # every row bends: principled.prepare does it (the record as before)
        return principled.prepare(m, si.material, ns, si.wo, si.front, active, ng=si.ng, values=values,
                                  smooth=smooth, nc=nc)
    wo, unbent = si.wo, ns
    bend = np.flatnonzero(~lambert)
    if len(bend):                           # bent here, so that prepare (ng=None) keeps every row's normal
        ns = ns.copy()
        ns[bend] = principled.valid_reflection_normal(ns[bend], si.ng[bend], wo[bend])
        if nc is not None:                  # the coat's own normal too, as prepare(ng=...) bends it
            nc = nc.copy()
            nc[bend] = principled.valid_reflection_normal(nc[bend], si.ng[bend], wo[bend])
    beyond = lambert & ~(dot(wo, ns) > 0.0)
    if beyond.any():
        wo = np.where(beyond[:, None], ns, wo)
    return principled.prepare(m, si.material, ns, wo, si.front, active, values=values, nd=unbent, smooth=smooth,
                              nc=nc)
