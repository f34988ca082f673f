"""Emissive triangles as lights: selection proportional to power (chi-square), uniform points (chi-square), pdfs."""
import numpy as np

from chi2 import chi2_quantile
from engine_core.accel import Accel
from engine_core.lights import mesh_emitters
from engine_core.sampling import rng


def _setup():
    g = np.random.default_rng(5)
    tri = g.normal(size=(40, 3, 3))
    tri[5] = tri[5, 0]                                   # a degenerate triangle: never chosen
    positions = tri.reshape(-1, 3)
    triangles = np.arange(len(positions)).reshape(-1, 3)
    emission = np.zeros((4, 3))
    emission[1], emission[2], emission[3] = (1, 1, 1), (5, 0.2, 0.1), (np.nan, 1, 1)
    material_idx = g.integers(0, 4, 40)
    material_idx[:4] = [0, 1, 2, 3]
    accel = Accel(positions, triangles, origin=np.zeros(3))
    return accel, material_idx, np.nan_to_num(emission, nan=0.0)


def _u(n, seed=0):
    keys = rng.path_keys(seed, np.arange(n), np.zeros(n, np.uint64))
    return rng.uniform(keys, 0), rng.uniform2(keys, 1)


def test_selection_is_proportional_to_power_chi_square():
    accel, material_idx, emission = _setup()
    table = mesh_emitters.build(accel, material_idx, emission)
    v = accel.vertices.astype(np.float64)
    area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    weight = area * (emission[material_idx[accel.tri_idx]] @ mesh_emitters.LUMINANCE)
    p = weight / weight.sum()
    assert np.isclose(table.cdf[-1], 1.0) and np.allclose(table.pdf_area * area, p)
    n = 1_000_000
    prim, _, _, _ = mesh_emitters.sample(table, accel, *_u(n))
    counts = np.bincount(prim, minlength=len(p)).astype(float)
    assert counts[p == 0].sum() == 0                    # zero-power and degenerate triangles never chosen
    keep = n * p >= 5
    stat = np.sum((counts[keep] - n * p[keep]) ** 2 / (n * p[keep]))
    assert stat < chi2_quantile(keep.sum() - 1), stat
    flat = np.where(p > 0, 1.0 / np.count_nonzero(p), 0.0)          # negative control: uniform selection
    k2 = n * flat >= 5
    assert np.sum((counts[k2] - n * flat[k2]) ** 2 / (n * flat[k2])) > chi2_quantile(k2.sum() - 1)


def test_points_are_uniform_on_each_triangle_chi_square():
    accel, material_idx, emission = _setup()
    table = mesh_emitters.build(accel, material_idx, emission)
    n = 1_000_000
    prim, y, n_y, pdf_area = mesh_emitters.sample(table, accel, *_u(n, 1))
    v = accel.vertices[prim].astype(np.float64)
    # barycentric coordinates of y; a uniform point has (b1, b2) uniform on the unit triangle
    e1, e2, d = v[:, 1] - v[:, 0], v[:, 2] - v[:, 0], y - v[:, 0]
    d11, d12, d22 = np.sum(e1 * e1, 1), np.sum(e1 * e2, 1), np.sum(e2 * e2, 1)
    d1, d2 = np.sum(d * e1, 1), np.sum(d * e2, 1)
    det = d11 * d22 - d12 * d12
    b1, b2 = (d22 * d1 - d12 * d2) / det, (d11 * d2 - d12 * d1) / det
    assert np.all(b1 > -1e-9) and np.all(b2 > -1e-9) and np.all(b1 + b2 < 1 + 1e-9)
    k = 20                                               # cells of a 20x20 grid inside the triangle
    i, j = np.minimum((b1 * k).astype(int), k - 1), np.minimum((b2 * k).astype(int), k - 1)
    full = (i + j) < k - 1                               # cells wholly inside the triangle: area 1/k^2 each
    counts = np.bincount((i * k + j)[full], minlength=k * k)
    cells = np.array([[a + b < k - 1 for b in range(k)] for a in range(k)]).ravel()
    expected = n * (1.0 / (k * k)) / 0.5                 # the triangle has area 1/2 in (b1, b2)
    stat = np.sum((counts[cells] - expected) ** 2 / expected)
    assert stat < chi2_quantile(cells.sum() - 1), stat
    assert np.allclose(np.linalg.norm(n_y, axis=1), 1.0) and np.all(pdf_area > 0)
    # negative control: points with b1 drawn uniformly instead of by the square-root warp are not uniform
    u1 = _u(n, 1)[1].astype(np.float64)
    bad_i = np.minimum(((1 - u1[:, 0]) * k).astype(int), k - 1)
    bad_j = np.minimum((u1[:, 1] * u1[:, 0] * k).astype(int), k - 1)
    bad_full = (bad_i + bad_j) < k - 1
    bad = np.bincount((bad_i * k + bad_j)[bad_full], minlength=k * k)
    assert np.sum((bad[cells] - expected) ** 2 / expected) > chi2_quantile(cells.sum() - 1)


def test_solid_angle_pdf_matches_area_pdf():
    pdf_area = np.array([2.0, 2.0, 0.5])
    dist2 = np.array([1.0, 4.0, 9.0])
    n_y = np.array([[0, 0, 1.0]] * 3)
    wi = np.array([[0, 0, -1.0], [0, 0.6, -0.8], [1.0, 0, 0]])     # the last one grazes: pdf 0
    p = mesh_emitters.solid_angle_pdf(pdf_area, dist2, n_y, wi)
    assert np.allclose(p, [2.0, 2.0 * 4.0 / 0.8, 0.0])
