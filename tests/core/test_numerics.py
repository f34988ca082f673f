"""Numerical extremes: watertight intersection, albedo near 1, tiny bright emitters."""
import numpy as np

from engine_core import Materials, RenderSettings, Scene, render
from engine_core.accel import Accel

from analytic_scenes import closed_box_scene, look_at_camera, uv_sphere


def test_watertight_at_edges_and_vertices_of_a_perturbed_closed_sphere():
    """Rays from inside aimed exactly at vertices and edge midpoints of a closed mesh all hit it (robust mode)."""
    v, t = uv_sphere(n_u=24, n_v=12)
    # weld the UV seam and the poles so the mesh is closed, then perturb every vertex
    key = np.round(v, 9)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    v, t = v[first], inverse.reshape(-1)[t]
    t = t[(t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2])]
    v = v * (1.0 + 0.05 * np.random.default_rng(0).uniform(-1, 1, size=(len(v), 1)))
    accel = Accel(v, t, origin=np.zeros(3))
    edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    targets = np.concatenate([v, 0.5 * (v[edges[:, 0]] + v[edges[:, 1]])])
    origins = np.random.default_rng(1).uniform(-0.1, 0.1, size=(len(targets), 3))
    d = targets - origins
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    hits = accel.intersect(origins.astype(np.float32), d.astype(np.float32))
    assert len(targets) > 1000 and np.all(hits.hit), np.count_nonzero(~hits.hit)


def test_albedo_near_one_keeps_the_mean_and_stays_bounded():
    """rho = 0.999 in a closed box: roulette (q = sqrt(beta) ~ 1) lets paths run to the max_bounces safety cap,
    whose bias is the dropped tail Le sum_{k > N+1} rho^k; the mean equals the truncated series."""
    rho, le, n = 0.999, 0.001, 64
    camera = look_at_camera(eye=(0, 0, 0), target=(0, 1, 0), half_width=0.9, size=(8, 8))
    film, stats = render(closed_box_scene(rho, le), camera,
                         RenderSettings(samples=16, max_bounces=n, use_nee=False, rr_depth=1))
    expected = le * (1 - rho ** (n + 2)) / (1 - rho)              # 0.0639: the cap's bias is 1 - 0.0639
    total = film.count.sum()
    mean = film.sum.sum(axis=0) / total
    se = np.sqrt((film.sum_sq.sum(axis=0) / total - mean ** 2) / total)
    assert np.all(np.abs(mean - expected) < 4 * se + 1e-12), (mean, expected)
    assert stats.rays <= total * (n + 2)                           # bounded by the cap


def test_tiny_bright_emitter_gives_the_analytic_irradiance():
    """A triangle of area 1e-8 m^2 and radiance 1e8 one meter above a Lambertian floor (albedo 1): the floor's
    radiance below it is L A cos^2 / (pi r^2) = 1 / pi, finite everywhere."""
    side = np.sqrt(2e-8)
    floor = np.array([[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]], np.float64)
    lamp = np.array([[0, 0, 1], [side, 0, 1], [0, side, 1]], np.float64)
    scene = Scene(np.concatenate([floor, lamp]), np.array([[0, 1, 2], [0, 2, 3], [4, 6, 5]]),
                  np.array([0, 0, 1]), Materials(albedo=[[1.0] * 3, [0.0] * 3], emission=[[0.0] * 3, [1e8] * 3]))
    camera = look_at_camera(eye=(0, -0.01, 3.0), target=(0, 0, 0), half_width=0.002, size=(4, 4))
    film, _ = render(scene, camera, RenderSettings(samples=16, max_bounces=0))
    img = film.mean()
    assert np.all(np.isfinite(img))
    assert np.allclose(img, 1.0 / np.pi, rtol=1e-3), img.mean()
