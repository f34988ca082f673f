"""Every light of a scene behind one interface: which light to sample, and the pdf of every strategy for MIS.

A path vertex draws one light source with probability proportional to its power: the emissive triangles as one
group (then a triangle by power, mesh_emitters.py), each Blender light (analytic.py), and the world (world.py).
The solid-angle pdf of a light sample includes that selection probability, so the estimator stays
f |cos| Li V / pdf with no further bookkeeping, and the BSDF strategy's hits are weighted against the same
numbers (pdf_emitter_hit, pdf_escape, pdf_light_hit).
"""
from dataclasses import dataclass

import numpy as np

from .. import geometry
from . import analytic, mesh_emitters
from . import world as world_light
from .light_set import SUN, LightSample, LightSet

GROUP_MESH, GROUP_WORLD = -1, -2       # source codes next to analytic light indices 0..K-1


@dataclass
class LightTable:
    emitters: object           # mesh_emitters.EmitterTable (pdf_area within the mesh group)
    lights: LightSet           # Blender lights (rebased frame)
    world: object              # world_light.World
    p_mesh: float              # probability of the mesh-emitter group
    p_world: float             # probability of the world (0 when it is black)
    p_lights: np.ndarray       # (K,) probability of each Blender light
    cdf: np.ndarray            # (K + 2,) inclusive CDF over [mesh group, lights..., world]

    @property
    def empty(self):
        return self.cdf[-1] <= 0.0 if len(self.cdf) else True


def build(emitters, lights, world, scene_radius, world_sampling=True):
    """Selection probabilities proportional to power (any positive choice is unbiased; power keeps noise low).

    Mesh group power: sum over triangles of pi A lum(Le) (two-sided: x 2). World: pi lum_avg x (pi R^2) x 4,
    its flux through the scene's bounding sphere of radius R. Blender lights: light_set.estimate_power.
    A constant world is not light-sampled: cosine-weighted BSDF sampling already has zero variance against it
    (up to visibility), and uniform sphere samples would waste half their rays below the horizon; only an
    environment image is (by luminance).
    """
    mesh_power = 0.0
    if not emitters.empty:
        mesh_power = 2.0 * np.pi * float(emitters.total_weight)
    world_power = 0.0
    if world_sampling and world.image is not None and not world.black:
        world_power = 4.0 * np.pi * world.mean_luminance() * np.pi * scene_radius ** 2
    # a sun's power is its irradiance over the scene's cross-section (light_set.selection_pmf's rule)
    light_w = np.where(lights.kind == SUN, lights.power * np.pi * scene_radius ** 2, lights.power)
    light_w = np.where(np.isfinite(light_w) & (light_w > 0.0), light_w, 0.0)
    total = mesh_power + world_power + float(light_w.sum())
    if total <= 0.0 or not np.isfinite(total):
        return LightTable(emitters, lights, world, 0.0, 0.0, np.zeros(len(lights)), np.zeros(len(lights) + 2))
    p_mesh, p_world = mesh_power / total, world_power / total
    p_lights = light_w / total
    cdf = np.cumsum(np.concatenate([[p_mesh], p_lights, [p_world]]))
    cdf /= cdf[-1]
    return LightTable(emitters, lights, world, p_mesh, p_world, p_lights, cdf)


def sample(table, accel, p, u_select, u_point):
    """One light sample per shading point p (N, 3): (LightSample, source (N,), target (N, 3)).

    LightSample.pdf includes the selection probability. source: GROUP_MESH, GROUP_WORLD or a Blender light index.
    target: for emissive triangles the sampled point itself (the caller offsets the shadow ray's far end off the
    triangle); NaN for the others, whose shadow ray runs to ``dist`` (inf toward the world and the sun).
    """
    n = len(p)
    out = LightSample.zeros(n)
    target = np.full((n, 3), np.nan)
    entry = np.minimum(np.searchsorted(table.cdf, u_select, side="right"), len(table.cdf) - 1)
    lo = np.where(entry > 0, table.cdf[np.maximum(entry - 1, 0)], 0.0)
    width = table.cdf[entry] - lo
    u_rescaled = np.clip((u_select - lo) / np.where(width > 0, width, 1.0), 0.0, 1.0 - 1e-12)
    k = len(table.lights)
    source = np.where(entry == 0, GROUP_MESH, np.where(entry == k + 1, GROUP_WORLD, entry - 1))

    rows = _rows(source == GROUP_MESH)
    if rows is not None:
        prim, y, n_y, pdf_area, b1, b2 = mesh_emitters.sample(table.emitters, accel, u_rescaled[rows],
                                                              u_point[rows], barycentrics=True)
        to_light = y - p[rows]
        dist2 = np.einsum("ij,ij->i", to_light, to_light)
        dist = np.sqrt(dist2)
        wi = to_light / np.where(dist > 0, dist, 1.0)[:, None]
        # the shadow ray ends just off the emitter, on the side it faces the shading point from
        target[rows] = geometry.offset_origin(y, np.abs(y) * geometry.GAMMA7, n_y, -wi)
        out.wi[rows], out.dist[rows] = wi, dist
        out.pdf[rows] = table.p_mesh * mesh_emitters.solid_angle_pdf(pdf_area, dist2, n_y, wi)
        out.Li[rows] = _emitter_radiance(table.emitters, prim, b1, b2, -wi)
    rows = _rows(source >= 0)
    if rows is not None:
        s = analytic.sample_li(table.lights, source[rows], p[rows], u_point[rows])
        out.wi[rows], out.dist[rows], out.Li[rows], out.is_delta[rows] = s.wi, s.dist, s.Li, s.is_delta
        out.pdf[rows] = s.pdf * table.p_lights[source[rows]]
    rows = _rows(source == GROUP_WORLD)
    if rows is not None:
        wi, L, pdf = world_light.sample(table.world, u_point[rows])
        out.wi[rows], out.dist[rows], out.Li[rows], out.pdf[rows] = wi, np.inf, L, pdf * table.p_world
    bad = ~(np.isfinite(out.pdf) & (out.pdf > 0.0))
    out.pdf[bad] = 0.0
    out.Li[bad] = 0.0
    return out, source, target


def _rows(mask):
    """The rows of ``mask`` as an index: a slice when it is every row (no gather, no scatter), None when empty."""
    if mask.all():
        return slice(None)
    rows = np.flatnonzero(mask)
    return rows if len(rows) else None


def _emitter_radiance(emitters, prim, b1, b2, wo):
    """Li (N, 3) at drawn emitter points: the row's constant Le, or a textured emitter's program evaluated at the
    point (barycentrics b1, b2 float32, seen from wo = -wi)."""
    Li = np.take(emitters.radiance, prim, axis=0)
    cells = emitters.textured
    if cells is not None:
        tex = np.flatnonzero(cells.row_of_prim[prim] >= 0)
        if len(tex):
            Li[tex] = mesh_emitters.emission_at(cells.shading, prim[tex], b1[tex], b2[tex], wo[tex])
    return Li


def pdf_emitter_hit(table, prim, dist2, n_y, wi, b1=None, b2=None):
    """Light-strategy pdf (N,) per solid angle of a BSDF ray that hit emissive triangle ``prim`` (accelerator ids)
    at squared distance dist2, for MIS: p_mesh pdf_area r^2 / |cos theta_y|. b1, b2: the hits' barycentrics
    (Hits.u, Hits.v), which find a textured emitter's cell (mesh_emitters.pdf_area_at); None: constant emitters'
    pdf alone (a textured emitter's cell factor is then left out)."""
    pdf_area = mesh_emitters.pdf_area_at(table.emitters, prim, b1, b2)
    return table.p_mesh * mesh_emitters.solid_angle_pdf(pdf_area, dist2, n_y, wi)


def pdf_escape(table, d):
    """Light-strategy pdf of an escaping direction d (N, 3): the world's share (the suns are separate)."""
    if table.p_world <= 0.0:
        return np.zeros(len(d))
    return table.p_world * world_light.pdf(table.world, d)


def pdf_light_hit(table, light_idx, p, wi):
    """Light-strategy pdf of a BSDF ray from p that reached Blender light ``light_idx`` (N,); for MIS."""
    return table.p_lights[light_idx] * analytic.pdf_li(table.lights, light_idx, p, wi)
