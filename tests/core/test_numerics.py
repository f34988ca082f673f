"""Numerical extremes: watertight intersection, albedo near 1, tiny bright emitters."""
import numpy as np
import pytest

from engine_core import Materials, RenderSettings, Scene, render
from engine_core.accel import Accel

from analytic_scenes import closed_box_scene, look_at_camera, uv_sphere

pytestmark = pytest.mark.usefixtures("backend")   # every render here on both backends (conftest.py)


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


def _floor_with_stray_triangle(far):
    """The emitter-lit floor of analytic_scenes under a dim sun (light selection shares samples between the sun
    and the emitter by the scene's bounding sphere), plus one sliver triangle reaching from the floor up to
    ``far`` m: (scene without it, scene with it)."""
    from analytic_scenes import floor_and_light_scene
    from engine_core.lights import light_set
    base = floor_and_light_scene()
    tilt = np.eye(4)
    tilt[:3, :3] = [[1, 0, 0], [0, 0.8, -0.6], [0, 0.6, 0.8]]                  # 37 degrees from the zenith
    sun = light_set.make_light(light_set.SUN, light_set.le_from_power(light_set.SUN, np.full(3, 0.3), sun_angle=0.05),
                               tilt, np.zeros(3), sun_angle=0.05)
    kw = dict(world_radiance=[0.0] * 3, lights=sun)
    clean = Scene(base.positions, base.triangles, base.material_idx, base.materials, **kw)
    v = np.vstack([base.positions, [[0.3, 0.3, 0.0], [0.4, 0.3, 0.0], [0.35, 0.2, far]]])
    n = len(base.positions)
    t = np.vstack([base.triangles, [[n, n + 1, n + 2]]])
    return clean, Scene(v, t, np.append(base.material_idx, 0), base.materials, **kw)


CAMERA = dict(eye=(0.0, -2.5, 1.5), target=(0, 0, 0), half_width=0.6, size=(24, 24))


def test_a_vertex_at_1e30_is_dropped_with_its_reason_and_the_rest_renders_as_without_it():
    """A sliver reaching 1e30 m (finite in float32): Cycles does not render it (nor anything past ~1e20 m: float32
    products overflow), so it is dropped and counted as 'far', and the image equals the scene without it bit for
    bit. Before, it made the scene's bounding sphere 1e30 m: the world took every light sample, the emitter none."""
    camera = look_at_camera(**CAMERA)
    settings = RenderSettings(samples=4, seed=2)
    clean, stray = _floor_with_stray_triangle(1e30)
    ref, _ = render(clean, camera, settings)
    img, stats = render(stray, camera, settings)
    assert stats.triangles_far == 1 and stats.triangles_nonfinite == 0 and stats.triangles_outliers == 0
    assert stats.far_extent == pytest.approx(1e30, rel=1e-6) and 0.1 < stats.scene_extent < 10.0
    assert np.array_equal(img.sum, ref.sum)


def test_outliers_left_out_of_the_bounds_keep_the_emitter_sampled(monkeypatch):
    """A 1e15 m sliver renders (Cycles shows it too). In the scene's bounds it would make the bounding sphere
    1e15 m: the world would take every light sample and the emitter none (the fireflies the issue saw). Left out,
    the error at equal samples stays that of the clean scene; put back in (negative control), it grows (RMSE
    0.119 against 0.053 at 8 spp, measured)."""
    import engine_core.accel as accel_module
    camera = look_at_camera(**CAMERA)
    _, stray = _floor_with_stray_triangle(1e15)
    truth, _ = render(stray, camera, RenderSettings(samples=256, seed=7))
    good, stats = render(stray, camera, RenderSettings(samples=8, seed=2))
    assert stats.triangles_outliers == 1 and stats.triangles_far == 0
    monkeypatch.setattr(accel_module, "OUTLIER_RATIO", np.inf)
    bad, stats = render(stray, camera, RenderSettings(samples=8, seed=2))
    assert stats.triangles_outliers == 0
    rmse = lambda film: np.sqrt(np.mean((film.mean() - truth.mean()) ** 2))  # noqa: E731
    assert rmse(bad) > 1.8 * rmse(good), (rmse(bad), rmse(good))              # measured 2.25x


def test_a_stray_1e10_sliver_renders_as_in_cycles_but_not_in_the_bounds():
    """Cycles renders a 1e10 m sliver (measured: image mean 0.8335 with it, 0.8080 without), so Kajiya keeps it;
    it is an outlier (over 2^20 times the scene), left out of the bounds that share light samples."""
    from engine_core.render import _scene_radius, prepare
    camera = look_at_camera(**CAMERA)
    clean, stray = _floor_with_stray_triangle(1e10)
    data = prepare(stray, camera)
    assert data.accel.n_outliers == 1 and data.accel.n_far == 0 and len(data.accel.tri_idx) == len(stray.triangles)
    assert _scene_radius(data.accel) == _scene_radius(prepare(clean, camera).accel)


def test_a_large_ground_plane_is_neither_dropped_nor_an_outlier():
    """A 1000 km floor under the scene is legitimate (ratio 1e6 < 2^20 of a ~1 m scene)."""
    _, big = _floor_with_stray_triangle(0.0)
    v = big.positions.copy()
    v[-3:] = [(-5e5, -5e5, 0.0), (5e5, -5e5, 0.0), (0.35, 5e5, 0.0)]
    accel = Accel(v, big.triangles, np.zeros(3))
    assert accel.n_far == accel.n_outliers == accel.n_dropped == 0


def test_nonfinite_vertices_are_counted_apart_from_far_ones():
    _, stray = _floor_with_stray_triangle(np.nan)
    accel = Accel(stray.positions, stray.triangles, np.zeros(3))
    assert accel.n_nonfinite == 1 and accel.n_far == 0 and accel.n_dropped == 1
    with np.errstate(all="raise"):                   # no numpy warning leaks out of the build
        Accel(_floor_with_stray_triangle(1e39)[1].positions, stray.triangles, np.zeros(3))
        Accel(_floor_with_stray_triangle(1e30)[1].positions, stray.triangles, np.zeros(3))
