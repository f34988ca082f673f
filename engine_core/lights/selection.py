"""Every light of a scene behind one interface, the LightTable (pbrt's LightSampler and SampleLi in one):

    table.sample(accel, p, u_select, u_point) -> NEESample     next-event estimation: one light point per vertex
    table.escaped(d)                          -> Escaped       the BSDF strategy's rays that leave the scene
    table.crossed(o, d, t_surface, camera)    -> Crossed       ... that pass through a Blender light on the way
    table.emitter_pdf(prim, dist2, n_y, wi, b1, b2)            ... that hit an emissive triangle: its light pdf
    table.emitter_radiance(prim, b1, b2, wo)                   Le at drawn emitter points (textured: the program's)
    table.hittable, table.empty

A path vertex draws one light source with probability proportional to its power: the emissive triangles as one
group (then a triangle by power, mesh_emitters.py), each Blender light (analytic.py), and the world (world.py).
The solid-angle pdf of a light sample includes that selection probability, so the estimator stays
f |cos| Li V / pdf with no further bookkeeping, and the BSDF strategy's radiance comes with the light strategy's
pdf of the same direction for MIS. The integrator reaches the light modules only through this table.
"""
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .. import geometry
from ..records import Record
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

    @property
    def has_emitters(self):
        """Whether any emissive triangle can be light-sampled (the BSDF strategy's hits on them are MIS-weighted)."""
        return not self.emitters.empty

    @cached_property
    def hittable(self):
        """Whether a BSDF ray can cross any Blender light (a point or spot light of some radius, a spread area)."""
        return len(self.lights) > 0 and bool(analytic.hittable(self.lights).any())

    def sample(self, accel, p, u_select, u_point):
        """One light sample per shading point p (N, 3): a NEESample (see ``_sample`` below)."""
        return _sample(self, accel, p, u_select, u_point)

    def escaped(self, d):
        """What rays leaving the scene along d (N, 3) float64 see: the world's radiance (None when it is black) and
        its light pdf, and each sun with an angle (Escaped)."""
        world = None if self.world.black else world_light.eval_radiance(self.world, d)
        suns = []
        if len(self.lights):
            sun_idx, Le_sun = analytic.escaped_radiance(self.lights, d)           # (S,), (n, S, 3)
            suns = [(int(s), Le_sun[:, j]) for j, s in enumerate(sun_idx)]
        return Escaped(self, d, world, suns)

    def crossed(self, o, d, t_surface, camera):
        """The Blender lights rays o + t d (float64) pass through before t_surface: Crossed (rows, light, Le).
        Camera rays see the lights visible to the camera, others those with MIS (Cycles)."""
        mask = self.lights.visible_camera if camera else self.lights.use_mis
        _, idx, Le = analytic.intersect(self.lights, o, d, t_surface, mask=mask)
        rows = np.flatnonzero(idx >= 0)
        return Crossed(rows=rows, light=idx[rows], Le=Le[rows])

    def crossed_pdf(self, light, origin, d):
        """Light-strategy pdf (N,) of directions d from ``origin`` that reached Blender lights ``light``."""
        return _pdf_light_hit(self, light, origin, d)

    def casts_shadow(self, source):
        """(N,) bool: whether the light samples of ``source`` (NEESample.source) need a shadow ray: emissive
        triangles and the world always, Blender lights unless their shadows are off."""
        casts = np.ones(len(source), bool)
        light = source >= 0
        if light.any():
            casts[light] = self.lights.cast_shadow[source[light]]
        return casts

    def emitter_radiance(self, prim, b1, b2, wo):
        """Li (N, 3) at emitter points drawn by ``sample``: accelerator primitives ``prim`` at barycentrics b1, b2
        (float32), seen from wo = -wi (_emitter_radiance; the compiled backend's light points on textured emitters)."""
        return _emitter_radiance(self.emitters, prim, b1, b2, wo)

    def emitter_pdf(self, prim, dist2, n_y, wi, b1=None, b2=None):
        """Light-strategy pdf (N,) of BSDF rays that hit emissive triangles ``prim`` (_pdf_emitter_hit)."""
        return _pdf_emitter_hit(self, prim, dist2, n_y, wi, b1, b2)


@dataclass
class NEESample(Record):
    """Next-event estimation's light sample per shading point: the light_set.LightSample fields and where the
    shadow ray goes."""
    wi: np.ndarray        # (N, 3) unit direction toward the light
    dist: np.ndarray      # (N,) distance to the light point, m (inf toward the world and the sun)
    Li: np.ndarray        # (N, 3) incident radiance, W sr^-1 m^-2 (delta lights: see LightSample)
    pdf: np.ndarray       # (N,) solid-angle pdf including the light's selection probability (0: no sample)
    is_delta: np.ndarray  # (N,) bool
    source: np.ndarray    # (N,) GROUP_MESH, GROUP_WORLD or the Blender light's index
    target: np.ndarray    # (N, 3) the shadow ray's far end on an emissive triangle (offset off it), NaN otherwise


@dataclass
class Crossed:
    """Blender lights crossed by rays: the rows that crossed one, which, and its radiance Le (n, 3)."""
    rows: np.ndarray
    light: np.ndarray
    Le: np.ndarray


class Escaped:
    """What escaping rays see: ``world`` (N, 3) radiance or None (a black world), ``suns`` [(light index, Le (N, 3))]
    of the suns with an angle; the light strategy's pdfs on demand (world_pdf(), sun_pdf(index))."""

    def __init__(self, table, d, world, suns):
        self.table, self.d, self.world, self.suns = table, d, world, suns

    def world_pdf(self):
        return _pdf_escape(self.table, self.d)

    def sun_pdf(self, index):
        n = len(self.d)
        return _pdf_light_hit(self.table, np.full(n, index), np.zeros((n, 3)), self.d)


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
    # a sun's power is its irradiance over the scene's cross-section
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


def _sample(table, accel, p, u_select, u_point):
    """One light sample per shading point p (N, 3): a NEESample.

    NEESample.pdf includes the selection probability. source: GROUP_MESH, GROUP_WORLD or a Blender light index.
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
    return NEESample(wi=out.wi, dist=out.dist, Li=out.Li, pdf=out.pdf, is_delta=out.is_delta, source=source,
                     target=target)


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


def _pdf_emitter_hit(table, prim, dist2, n_y, wi, b1=None, b2=None):
    """Light-strategy pdf (N,) per solid angle of a BSDF ray that hit emissive triangle ``prim`` (accelerator ids)
    at squared distance dist2, for MIS: p_mesh pdf_area r^2 / |cos theta_y|. b1, b2: the hits' barycentrics
    (Hits.u, Hits.v), which find a textured emitter's cell (mesh_emitters.pdf_area_at); None: constant emitters'
    pdf alone (a textured emitter's cell factor is then left out)."""
    pdf_area = mesh_emitters.pdf_area_at(table.emitters, prim, b1, b2)
    return table.p_mesh * mesh_emitters.solid_angle_pdf(pdf_area, dist2, n_y, wi)


def _pdf_escape(table, d):
    """Light-strategy pdf of an escaping direction d (N, 3): the world's share (the suns are separate)."""
    if table.p_world <= 0.0:
        return np.zeros(len(d))
    return table.p_world * world_light.pdf(table.world, d)


def _pdf_light_hit(table, light_idx, p, wi):
    """Light-strategy pdf of a BSDF ray from p that reached Blender light ``light_idx`` (N,); for MIS."""
    return table.p_lights[light_idx] * analytic.pdf_li(table.lights, light_idx, p, wi)
