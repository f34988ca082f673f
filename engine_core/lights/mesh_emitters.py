"""Emissive triangles as area lights: chosen with probability proportional to power, then a point on the triangle.

A triangle j of area A_j with (two-sided) radiance Le_j emits power 2 pi A_j lum(Le_j); it is picked with
P_j = A_j lum(Le_j) / sum_k A_k lum(Le_k), then a point y is drawn uniformly on it, so the pdf of y per unit area is
P_j / A_j. The solid-angle pdf seen from x is  p(w) = (P_j / A_j) r^2 / |cos theta_y|.

Textured emitters (a shader program sets the emission per point: Materials.textured_emission) are drawn by their
texel luminance instead. The square-root warp (u0, u1) -> (b1, b2) = (1 - sqrt(u0), u1 sqrt(u0)) preserves area, so
a G x G grid of the unit square cuts the triangle into G^2 cells of area A_j / G^2 each; a triangle gets a
piecewise-constant density over its cells (TexturedCells), tabulated once from the program's emission:

    w_c = lum_c + FLOOR * mean_c' lum_c'        lum_c: mean luminance at S x S points of cell c
    P_c|j = w_c / sum_c' w_c'                   P_j from the weight A_j mean_c lum_c (~ the triangle's power)
    pdf_area(y in cell c of j) = P_j P_c|j G^2 / A_j

The BSDF strategy's hits find their cell by inverting the warp (pdf_area_at), so both strategies of MIS weigh a
point with the same number.
"""
from dataclasses import dataclass

import numpy as np

from ..nodes import HitContext
from ..records import SurfaceInteraction
from ..scene import Materials
from ..vec import LUMINANCE, dot, normalize, take

CELL_BUDGET = 1 << 18   # program evaluations (points) a table's tabulation may spend: bounds memory and build time
MAX_GRID = 16           # G for a scene of a few textured triangles
FLOOR = 0.1             # share of a triangle's mean cell luminance every cell gets (see TexturedCells)
_CHUNK = 1 << 16        # points per program run while tabulating (peak memory of the program's registers)


@dataclass
class EmitterShading:
    """What a shader program reads at points drawn on emitters (nodes.HitContext's ``scene``)."""
    accel: object              # accel.Accel: rebased vertices, normals, tri_idx, origin
    materials: Materials       # programs and the constant rows
    material_idx: np.ndarray   # (T,) int64 material row per scene triangle
    normals: np.ndarray        # (T, 3, 3) corner normals per scene triangle, or None (flat)
    attributes: dict           # scene.Scene.attributes (per-corner data the programs read), or None
    instances: object          # scene.Instances, or None
    camera: object = None      # scene.Camera (Texture Coordinate > Camera, Window), or None


@dataclass
class TexturedCells:
    """Per-triangle piecewise-constant densities over the warp's G x G cells, one row per textured emitter.

    Cell c = i G + k holds u0 in [i/G, (i+1)/G), u1 in [k/G, (k+1)/G). The luminance lum_c is the mean over S x S
    fixed points at the centres of a sub-grid of the cell (S = 2 when the budget allows, else 1): a box filter of
    the texture over the cell, so a feature thinner than a cell (a checker's line, a bright texel) still raises its
    cell's weight, where the cell's centre alone would miss it half the time. The FLOOR share keeps every cell of
    a triangle whose tabulated mean is above 0 at a positive probability, so light sampling alone reaches every
    point where the emission is non-zero even if the tabulation saw 0 there (unbiased), and P_c|j G^2 >=
    FLOOR / (1 + FLOOR): a cell the tabulation underrated draws at least 1/11 of the uniform density. A triangle
    whose every tabulated point is black gets P_j = 0: light sampling never draws it and pdf_area_at returns 0
    there, so the BSDF strategy's MIS weight is 1 (path._MIS in both 'MIS' and 'LIGHT'): still unbiased.
    """
    grid: int                    # G, cells per side of the unit square
    row_of_prim: np.ndarray      # (T',) int64 row per accelerator primitive, -1 for untextured primitives
    pmf: np.ndarray              # (E_t, G*G) float64 P(cell | triangle), sums to 1 per row
    marginal_cdf: np.ndarray     # (E_t, G) float64 inclusive CDF over i (u0's cell)
    conditional_cdf: np.ndarray  # (E_t, G, G) float64 inclusive CDF over k (u1's cell) given i
    shading: EmitterShading      # what the programs read at drawn points


@dataclass
class EmitterTable:
    prim: np.ndarray        # (E,) int64, accelerator primitive of each emitter
    cdf: np.ndarray         # (E,) float64, inclusive CDF of the selection probabilities, cdf[-1] == 1
    pdf_area: np.ndarray    # (T',) float64 per accelerator primitive: P_j / A_j (0 for non-emitters; pdf_area_at)
    radiance: np.ndarray = None  # (T', 3) float64 per accelerator primitive: emitted radiance Le
    total_weight: float = 0.0    # sum_j A_j lum(Le_j), the group's selection weight (x 2 pi = its power)
    vertices: np.ndarray = None  # (E, 3, 3) float64 corners of each emitter (the accelerator's float32 values)
    textured: TexturedCells = None  # cell densities of the textured emitters, or None (none in the scene)

    @property
    def empty(self):
        return len(self.prim) == 0


def build(accel, material_idx, emission, scene=None, camera=None):
    """The emitter table over the accelerator's primitives; emission (M, 3) radiance per material.

    scene: the scene.Scene, whose materials' shader programs (Materials.textured_emission) make textured emitters;
    None (or no such program): constant emitters only, exactly the table of emission alone. camera: the
    scene.Camera, for programs that read camera-space coordinates.
    """
    n_prim = len(accel.tri_idx)
    is_textured = _textured_rows(scene, len(emission))
    if n_prim == 0:
        return EmitterTable(np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.zeros((0, 3)))
    if is_textured is None:
        return _build_constant(accel, material_idx, emission, n_prim)
    mat = np.take(material_idx, accel.tri_idx)
    Le = np.take(emission, mat, axis=0)                                    # (T', 3)
    textured_prim = is_textured[mat]
    lum = np.where(textured_prim, 0.0, Le @ LUMINANCE)  # a program's emission replaces its row's (Materials)
    prim_c = np.flatnonzero(lum > 0.0)
    area_c, v_c = _areas(accel, prim_c)
    weight_c = area_c * lum[prim_c]
    prim_t = np.flatnonzero(textured_prim)
    area_t, v_t = _areas(accel, prim_t)
    shading = EmitterShading(accel, scene.materials, np.asarray(material_idx, np.int64), scene.normals,
                             scene.attributes, scene.instances, camera)
    grid, sub = _grid_size(len(prim_t))
    lum_cells = _tabulate(shading, prim_t, grid, sub)                      # (E_t, G*G)
    weight_t = area_t * lum_cells.mean(axis=1)
    ok = np.isfinite(weight_t) & (weight_t > 0.0)
    cells = _cells(lum_cells[ok], prim_t[ok], grid, n_prim, shading)
    return _table(np.concatenate([prim_c, prim_t]), np.concatenate([area_c, area_t]),
                  np.concatenate([weight_c, weight_t]), np.concatenate([v_c, v_t]), Le, n_prim, cells)


def _build_constant(accel, material_idx, emission, n_prim):
    """The table of constant emitters alone (the table before textured emitters, bit for bit)."""
    if not np.any(np.asarray(emission) > 0.0):
        # no material emits (emission >= 0): every lum below is 0 and the table empty, so skip the per-primitive
        # arrays (an empty table's pdf_area and radiance are never read; zeros cost no memory until touched)
        return EmitterTable(np.zeros(0, np.int64), np.zeros(0), np.zeros(n_prim), np.zeros((n_prim, 3)))
    Le = np.take(emission, np.take(material_idx, accel.tri_idx), axis=0)     # (T', 3)
    lum = Le @ LUMINANCE
    candidates = np.flatnonzero(lum > 0.0)            # only emissive primitives need an area (big scenes: few)
    area, v = _areas(accel, candidates)
    return _table(candidates, area, area * lum[candidates], v, Le, n_prim)


def _table(prim, area, weight, v, Le, n_prim, cells=None):
    """The table of candidate emitters ``prim`` (areas m^2, selection weights, corners), keeping the positive,
    finite weights: P_j = weight_j / sum_k weight_k, pdf_area = P_j / A_j per accelerator primitive."""
    ok = np.isfinite(weight) & (weight > 0.0)
    prim, area, weight, v = prim[ok], area[ok], weight[ok], v[ok]
    pdf_area = np.zeros(n_prim)
    if len(prim) == 0:
        return EmitterTable(prim, np.zeros(0), pdf_area, Le, textured=cells)
    total = weight.sum()
    cdf = np.cumsum(weight) / total
    cdf[-1] = 1.0
    pdf_area[prim] = (weight / total) / area
    return EmitterTable(prim, cdf, pdf_area, Le, float(total), v, cells)


def _areas(accel, prim):
    """(area (E,) m^2, corners (E, 3, 3) float64) of accelerator primitives ``prim``."""
    v = accel.vertices[prim].astype(np.float64)
    return 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1), v


def _textured_rows(scene, n_materials):
    """(M,) bool materials whose program sets the emission, or None when there are none (or no scene)."""
    if scene is None or not scene.materials.programs:
        return None
    rows = np.asarray(scene.materials.textured_emission, bool)
    return rows if len(rows) == n_materials and rows.any() else None


def _grid_size(n_tri):
    """(G, S) for n_tri textured triangles: G^2 S^2 n_tri <= CELL_BUDGET where it can (G in 1..MAX_GRID, S 2 or 1).
    A few triangles get 16 x 16 cells; from 16384 triangles on, one cell each (the texture then varies mostly from
    triangle to triangle, which the triangle CDF captures)."""
    per_tri = CELL_BUDGET // max(n_tri, 1)
    grid = int(np.clip(np.floor(np.sqrt(per_tri / 4.0)), 1, MAX_GRID))
    return grid, (2 if per_tri >= 4 * grid * grid else 1)


def _cell_points(grid, sub):
    """(u0, u1) (G^2 S^2,) float64 at the centres of an S x S sub-grid of each cell, cell-major (cell c's points
    are rows c S^2 .. (c + 1) S^2 - 1)."""
    ci, ck, a, b = np.meshgrid(*(np.arange(n) for n in (grid, grid, sub, sub)), indexing="ij")
    return ((ci + (a + 0.5) / sub) / grid).ravel(), ((ck + (b + 0.5) / sub) / grid).ravel()


def warp(u0, u1):
    """Area-preserving square-root warp of the unit square onto the triangle: (b1, b2) = (1 - sqrt u0, u1 sqrt u0)."""
    su = np.sqrt(u0)
    return 1.0 - su, u1 * su


def unwarp(b1, b2):
    """The warp's inverse: u0 = (1 - b1)^2, u1 = b2 / (1 - b1) (0 at the corner b1 = 1); float64 (N,)."""
    su = 1.0 - np.asarray(b1, np.float64)
    u1 = np.asarray(b2, np.float64) / np.where(su > 0.0, su, 1.0)
    return su * su, np.where(su > 0.0, u1, 0.0)


def _tabulate(shading, prim, grid, sub):
    """lum_c (E_t, G^2) float64: the mean luminance of the program's emission at each cell's S^2 points."""
    u0, u1 = _cell_points(grid, sub)
    b1, b2 = (b.astype(np.float32) for b in warp(u0, u1))
    per_tri = len(u0)
    lum = np.zeros((len(prim), grid * grid))
    step = max(_CHUNK // per_tri, 1)
    for a in range(0, len(prim), step):         # chunks of triangles, so the program's registers stay bounded
        chunk = prim[a:a + step]
        n = len(chunk)
        Le = emission_at(shading, np.repeat(chunk, per_tri), np.tile(b1, n), np.tile(b2, n))
        lum[a:a + n] = (Le @ LUMINANCE).reshape(n, grid * grid, sub * sub).mean(axis=2)
    return lum


def _cells(lum, prim, grid, n_prim, shading):
    """TexturedCells from the tabulated lum_c (E_t, G^2) of the kept textured emitters ``prim``; None if none."""
    if len(prim) == 0:
        return None
    w = lum + FLOOR * lum.mean(axis=1, keepdims=True)                # every cell > 0 (the triangle's mean is)
    w = w.reshape(-1, grid, grid)
    row_sum = w.sum(axis=2)                                          # (E_t, G) marginal weight of each i
    marginal = np.cumsum(row_sum, axis=1) / row_sum.sum(axis=1, keepdims=True)
    conditional = np.cumsum(w, axis=2) / row_sum[:, :, None]
    marginal[:, -1], conditional[:, :, -1] = 1.0, 1.0
    row_of_prim = np.full(n_prim, -1, np.int64)
    row_of_prim[prim] = np.arange(len(prim))
    pmf = (w / row_sum.sum(axis=1)[:, None, None]).reshape(len(prim), grid * grid)
    return TexturedCells(grid, row_of_prim, pmf, marginal, conditional, shading)


def emission_at(shading, prim, b1, b2, wo=None):
    """Le (N, 3) float64 W sr^-1 m^-2 of emitter points: accelerator primitives ``prim`` (N,) at barycentrics
    b1, b2 (N,) float32 (Embree's u, v), seen from direction wo (N, 3) (None: from the front, along the normal).

    The point gets a SurfaceInteraction as a hit would (geometry.surface_interaction: ng turned toward wo, ns
    interpolated from the corner normals), and each material's program runs once over its points (a loop over
    materials); materials without an emission program give their row's constant.
    """
    accel, materials = shading.accel, shading.materials
    verts = take(accel.vertices, prim).astype(np.float64)
    c1, c2 = b1.astype(np.float64)[:, None], b2.astype(np.float64)[:, None]
    p = (1.0 - c1 - c2) * verts[:, 0] + c1 * verts[:, 1] + c2 * verts[:, 2]
    ng = take(accel.normals, prim).astype(np.float64)
    if wo is None:
        wo, front = ng, np.ones(len(prim), bool)
    else:
        front = dot(ng, wo) >= 0.0
        ng = ng * np.where(front, 1.0, -1.0)[:, None]
    tri = accel.tri_idx[prim]
    ns = ng
    if shading.normals is not None:
        cn = take(shading.normals, tri).astype(np.float64)
        ns = normalize((1.0 - c1 - c2) * cn[:, 0] + c1 * cn[:, 1] + c2 * cn[:, 2])
        ns = ns * np.where(dot(ns, ng) < 0.0, -1.0, 1.0)[:, None]
        bad = ~(dot(ns, ns) > 0.0)
        ns[bad] = ng[bad]
    material = shading.material_idx[tri]
    si = SurfaceInteraction(p=p, p_error=np.zeros_like(p), ng=ng, ns=ns, front=front, wo=wo, material=material,
                            prim=tri, b1=b1, b2=b2)
    Le = take(materials.emission, material).copy()
    programs = materials.programs
    for row in np.unique(material):
        program = programs[row]
        if program is None or "emission" not in program.outputs:
            continue
        rows = np.flatnonzero(material == row)
        Le[rows] = Materials.clean("emission", program.run(HitContext(shading, si, rows))["emission"])
    return Le


def sample(table, accel, u_select, u_point, barycentrics=False):
    """Pick emitter points: returns (prim (N,), y (N, 3) float64, n_y (N, 3) unit normal, pdf_area (N,) m^-2),
    and with ``barycentrics`` also the point's (b1, b2) (N,) float32 (for emission_at).

    u_select: (N,) uniform; u_point: (N, 2) uniform. A constant emitter's point is uniform on the triangle
    (square-root warp); a textured emitter's is uniform in a cell drawn from its TexturedCells (u_point picks the
    cell's row i and column k, each rescaled into the cell), so pdf_area = P_j P_c|j G^2 / A_j.
    """
    j = np.minimum(np.searchsorted(table.cdf, u_select, side="right"), len(table.cdf) - 1)
    prim = table.prim[j]
    v = take(table.vertices, j)
    u0 = u_point[:, 0].astype(np.float64)
    u1 = u_point[:, 1].astype(np.float64)
    pdf_area = table.pdf_area[prim]
    cells = table.textured
    if cells is not None:
        row = cells.row_of_prim[prim]
        tex = np.flatnonzero(row >= 0)
        if len(tex):
            u0[tex], u1[tex], factor = _sample_cell(cells, row[tex], u0[tex], u1[tex])
            pdf_area[tex] = pdf_area[tex] * factor
    su = np.sqrt(u0)[:, None]
    b1 = 1.0 - su
    b2 = u1[:, None] * su
    y = v[:, 0] * (1.0 - b1 - b2) + v[:, 1] * b1 + v[:, 2] * b2
    if barycentrics:
        return prim, y, take(accel.normals, prim), pdf_area, b1[:, 0].astype(np.float32), b2[:, 0].astype(np.float32)
    return prim, y, take(accel.normals, prim), pdf_area


def _sample_cell(cells, row, u0, u1):
    """Draw a cell (i from the marginal with u0, k given i with u1) and the point's (u0, u1) inside it, each uniform
    rescaled into its cell; returns (u0, u1, P_c|j G^2), all (N,) float64."""
    g = cells.grid
    i, u0 = _invert_cdf(cells.marginal_cdf[row], u0)
    k, u1 = _invert_cdf(cells.conditional_cdf[row, i], u1)
    below_one = np.nextafter(1.0, 0.0)
    u0 = np.minimum((i + u0) / g, below_one)
    u1 = np.minimum((k + u1) / g, below_one)
    return u0, u1, cells.pmf[row, i * g + k] * (g * g)


def _invert_cdf(cdf, u):
    """Per row of cdf (N, G) inclusive: the index x with cdf[x-1] <= u < cdf[x] and u rescaled to [0, 1) in it."""
    x = np.minimum(np.count_nonzero(cdf <= u[:, None], axis=1), cdf.shape[1] - 1)
    n = np.arange(len(u))
    lo = np.where(x > 0, cdf[n, np.maximum(x - 1, 0)], 0.0)
    width = cdf[n, x] - lo
    return x, np.clip((u - lo) / np.where(width > 0.0, width, 1.0), 0.0, 1.0)


def pdf_area_at(table, prim, b1=None, b2=None):
    """pdf per unit area (N,) m^-2 of drawing the point at barycentrics (b1, b2) of accelerator primitives ``prim``:
    P_j / A_j, times P_c|j G^2 on textured emitters (the cell found by unwarp); P_j / A_j when b1 is None."""
    pdf_area = table.pdf_area[prim]
    cells = table.textured
    if cells is None or b1 is None:
        return pdf_area
    row = cells.row_of_prim[prim]
    tex = np.flatnonzero(row >= 0)
    if len(tex) == 0:
        return pdf_area
    g = cells.grid
    u0, u1 = unwarp(take(b1, tex), take(b2, tex))
    i = np.clip((u0 * g).astype(np.int64), 0, g - 1)
    k = np.clip((u1 * g).astype(np.int64), 0, g - 1)
    pdf_area[tex] = pdf_area[tex] * cells.pmf[row[tex], i * g + k] * (g * g)
    return pdf_area


def solid_angle_pdf(pdf_area, dist2, n_y, wi):
    """Convert an area pdf at y to solid angle at x: pdf_area r^2 / |cos theta_y| (0 where cos = 0)."""
    cos_y = np.abs(dot(n_y, wi))
    return np.where(cos_y > 0.0, pdf_area * dist2 / np.where(cos_y > 0.0, cos_y, 1.0), 0.0)
