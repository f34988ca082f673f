"""Kajiya's estimator on analytic scenes: furnace, the closed-box Neumann series, Russian roulette, strategies."""
import numpy as np
import pytest

from engine_core import DebugSwitches, RenderSettings, render
from engine_core.integrators import path as path_integrator

from analytic_scenes import closed_box_scene, floor_and_light_scene, furnace_scene, look_at_camera

pytestmark = pytest.mark.usefixtures("backend")   # every render here on both backends (conftest.py)

FURNACE_CAMERA = dict(eye=(0, -4, 0), target=(0, 0, 0), half_width=0.3, size=(32, 32))


def _render(scene, camera, prune=True, strategy="MIS", **kw):
    film, stats = render(scene, camera, RenderSettings(debug=DebugSwitches(strategy=strategy, prune=prune), **kw))
    return film, stats


def _sphere_mask(camera, radius=0.99, reduce=np.all):
    """Pixels whose corners (reduce=np.all: all, np.any: any) see a sphere of ``radius`` at the origin."""
    from engine_core.camera import generate_rays
    w, h = camera.width, camera.height
    pix = np.repeat(np.arange(w * h), 4)
    corners = np.tile(np.array([[0, 0], [1, 0], [0, 1], [1, 1]], np.float64) * 0.999 + 0.0005, (w * h, 1))
    o, d, _ = generate_rays(camera, pix, corners, np.zeros(3))
    o, d = o.astype(np.float64), d.astype(np.float64)
    b = np.sum(o * d, axis=1)
    disc = b * b - (np.sum(o * o, axis=1) - radius ** 2)
    return reduce((disc > 0).reshape(-1, 4), axis=1).reshape(h, w)


@pytest.mark.parametrize("use_nee", [False, True])
def test_open_furnace_is_exact(use_nee):
    """Lambertian albedo 0.8 under a uniform world of radiance 1: L = 0.8 exactly on the sphere, 1 elsewhere."""
    camera = look_at_camera(**FURNACE_CAMERA)
    film, _ = _render(furnace_scene(0.8), camera, samples=4, use_nee=use_nee)
    img = film.mean()
    mask = _sphere_mask(camera)
    assert mask.sum() > 100
    assert np.abs(img[mask] - 0.8).max() < 1e-6
    background = ~_sphere_mask(camera, radius=1.02, reduce=np.any)
    assert background.sum() > 100
    assert np.array_equal(img[background], np.ones_like(img[background]))


def test_open_furnace_with_world_light_sampling_and_mis():
    """The furnace under a uniform environment *image* (so the world is light-sampled) with MIS: unbiased,
    |mean - 0.8| < 3e-3 at 64 spp."""
    from engine_core import Scene
    from engine_core.lights.world import build_world
    base = furnace_scene(0.8)
    scene = Scene(base.positions, base.triangles, base.material_idx, base.materials,
                  world=build_world([0, 0, 0], np.ones((8, 16, 3))))
    camera = look_at_camera(**FURNACE_CAMERA)
    film, _ = _render(scene, camera, samples=64, use_nee=True)
    mask = _sphere_mask(camera)
    img, se = film.mean()[mask], film.std_error()[mask]
    assert abs(img.mean() - 0.8) < 3e-3
    assert np.mean(np.abs(img - 0.8) < 4.5 * se + 1e-9) > 0.995
    assert np.all(film.mean()[~_sphere_mask(camera, radius=1.02, reduce=np.any)] == 1.0)


@pytest.mark.parametrize("max_bounces", [0, 1, 2, 4, 12])
def test_closed_box_depth_series_exact(max_bounces):
    """Camera inside a closed box, rho = 0.8, Le = 0.2, BSDF sampling, no roulette: each pixel is exactly the
    truncated Neumann series  sum_{i=0}^{N+1} Le rho^i = 1 - 0.8^(N+2)  (Cycles: N bounces = N+1 reflections;
    Cycles gives 0.36, 0.488, 0.5904, 0.73786 for N = 0, 1, 2, 4 in blend_scenes/closed_box.json)."""
    camera = look_at_camera(eye=(0, 0, 0), target=(0, 1, 0), half_width=0.9, size=(16, 16))
    film, _ = _render(closed_box_scene(), camera, samples=1, max_bounces=max_bounces, use_nee=False,
                      rr_depth=1 << 30)
    expected = 1.0 - 0.8 ** (max_bounces + 2)
    assert np.abs(film.mean() - expected).max() < 1e-12


def test_closed_box_off_by_one_is_detected():
    # negative control: the series truncated one term early differs by Le rho^(N+1)
    camera = look_at_camera(eye=(0, 0, 0), target=(0, 1, 0), half_width=0.9, size=(8, 8))
    film, _ = _render(closed_box_scene(), camera, samples=1, max_bounces=2, use_nee=False, rr_depth=1 << 30)
    assert np.abs(film.mean() - (1.0 - 0.8 ** 3)).min() > 0.05


@pytest.mark.parametrize("rho", [0.5, 0.9, 0.99])
def test_russian_roulette_unbiased(rho):
    """Closed box with Le = 1 - rho: L = 1 for infinitely many bounces; roulette must keep the mean at 1."""
    camera = look_at_camera(eye=(0, 0, 0), target=(0, 1, 0), half_width=0.9, size=(16, 16))
    n_bounces = 2000 if rho == 0.99 else 400                 # truncation bias rho^(N+2) below 2e-9
    film, _ = _render(closed_box_scene(rho, 1.0 - rho), camera, samples=64, max_bounces=n_bounces,
                      use_nee=False, rr_depth=1)
    samples = film.count.sum()
    var = film.sum_sq.sum(axis=0) / samples - (film.sum.sum(axis=0) / samples) ** 2
    mean = film.sum.sum(axis=0) / samples
    assert np.all(np.abs(mean - 1.0) < 4 * np.sqrt(var / samples) + 1e-9), (mean, np.sqrt(var / samples))


def test_russian_roulette_without_compensation_is_biased(monkeypatch):
    # negative control: dropping the 1/q division makes the same test fail
    def uncompensated(beta, u, eta_scale=None):
        return u < np.minimum(path_integrator.max_rgb(beta), 1.0), beta
    monkeypatch.setattr(path_integrator, "russian_roulette", uncompensated)
    camera = look_at_camera(eye=(0, 0, 0), target=(0, 1, 0), half_width=0.9, size=(16, 16))
    film, _ = _render(closed_box_scene(0.9, 0.1), camera, samples=64, max_bounces=400, use_nee=False, rr_depth=1,
                      backend="NUMPY")                   # the patch is the NumPy core's (kernels: test_backends)
    samples = film.count.sum()
    mean = film.sum.sum(axis=0) / samples
    var = film.sum_sq.sum(axis=0) / samples - mean ** 2
    assert np.all(np.abs(mean - 1.0) > 4 * np.sqrt(var / samples))


def test_nee_and_bsdf_sampling_agree_on_closed_box():
    """The two strategies estimate the same terms: NEE+MIS mean equals the exact series within noise."""
    camera = look_at_camera(eye=(0, 0, 0), target=(0, 1, 0), half_width=0.9, size=(16, 16))
    film, _ = _render(closed_box_scene(), camera, samples=64, max_bounces=4, use_nee=True, rr_depth=1 << 30)
    expected = 1.0 - 0.8 ** 6
    n = film.count.sum()
    mean = film.sum.sum(axis=0) / n
    se = np.sqrt((film.sum_sq.sum(axis=0) / n - mean ** 2) / n)
    assert np.all(np.abs(mean - expected) < 4 * se + 1e-12), (mean, expected, se)


@pytest.mark.parametrize("estimator", ["DIRECT", "WHITTED"])
def test_truncated_estimators_on_closed_box(estimator):
    """DIRECT keeps terms i <= 1 (Le + Le rho = 0.36 here); WHITTED equals it when no delta lobes exist."""
    camera = look_at_camera(eye=(0, 0, 0), target=(0, 1, 0), half_width=0.9, size=(16, 16))
    film, _ = _render(closed_box_scene(), camera, samples=1, max_bounces=12, use_nee=False, estimator=estimator)
    assert np.abs(film.mean() - 0.36).max() < 1e-12
    with_nee, _ = _render(closed_box_scene(), camera, samples=64, max_bounces=12, estimator=estimator)
    n = with_nee.count.sum()
    mean = with_nee.sum.sum(axis=0) / n
    se = np.sqrt((with_nee.sum_sq.sum(axis=0) / n - mean ** 2) / n)
    assert np.all(np.abs(mean - 0.36) < 4 * se + 1e-12), (mean, se)


def test_whitted_is_bit_identical_to_direct_without_delta_lobes():
    camera = look_at_camera(eye=(0.1, 0, 0.2), target=(0, 1, 0), half_width=0.9, size=(16, 16))
    a, _ = _render(closed_box_scene(0.7, 0.3), camera, samples=8, estimator="DIRECT")
    b, _ = _render(closed_box_scene(0.7, 0.3), camera, samples=8, estimator="WHITTED")
    c, _ = _render(closed_box_scene(0.7, 0.3), camera, samples=8, estimator="PATH")
    assert np.array_equal(a.sum, b.sum)
    assert c.mean().mean() > a.mean().mean() * 1.5          # PATH adds the higher terms


def test_unknown_estimator_is_a_clear_error():
    camera = look_at_camera(eye=(0, 0, 0), target=(0, 1, 0), size=(4, 4))
    with pytest.raises(ValueError, match="unknown estimator"):
        _render(closed_box_scene(), camera, samples=1, estimator="BIDIR")


def test_light_samples_split_reduces_variance_without_bias():
    """A light close over a floor: 4 shadow rays per vertex lower each pixel's variance and keep the image mean."""
    camera = look_at_camera(eye=(0, -1.5, 0.25), target=(0, 0, 0), half_width=0.5, size=(16, 16))
    stats = {}
    for m in (1, 4):
        film, _ = _render(floor_and_light_scene(light_half=0.6, height=0.3), camera, samples=32, max_bounces=1,
                          light_samples=m, stratified=False)
        var_px = film.std_error() ** 2                        # variance of each pixel's mean
        stats[m] = (film.mean().mean(axis=(0, 1)), var_px.sum(axis=(0, 1)) / var_px[..., 0].size ** 2,
                    var_px.mean())
    (m1, v1, px1), (m4, v4, px4) = stats[1], stats[4]
    assert np.all(np.abs(m1 - m4) < 4 * np.sqrt(v1 + v4)), (m1, m4)
    # measured: 0.76x; only the light-sampling share of the variance splits (the BSDF sample's MIS share stays)
    assert px4 < 0.85 * px1, (px1, px4)


def test_pruning_keeps_the_image_bit_for_bit():
    """The furnace has no emitters: skipping next-event estimation must not change a single bit."""
    camera = look_at_camera(**FURNACE_CAMERA)
    scene = furnace_scene(0.5)
    pruned, _ = _render(scene, camera, samples=4, prune=True)
    full, _ = _render(scene, camera, samples=4, prune=False)
    assert np.array_equal(pruned.sum, full.sum) and np.array_equal(pruned.sum_sq, full.sum_sq)


def test_scene_describes_what_is_modelled():
    assert furnace_scene().describe() == "1 diffuse, world"
    assert closed_box_scene().describe() == "1 diffuse, 1 emissive (12 triangles), no world light"


def _smooth_sphere_normals(scene):
    """Corner normals of a sphere centered at the origin: the normalised vertex positions."""
    corners = scene.positions[scene.triangles]
    return corners / np.linalg.norm(corners, axis=2, keepdims=True)


def test_smooth_shaded_furnace_stays_at_albedo():
    from engine_core import Scene
    base = furnace_scene(0.8)
    scene = Scene(base.positions, base.triangles, base.material_idx, base.materials, base.world_radiance,
                  normals=_smooth_sphere_normals(base))
    camera = look_at_camera(**FURNACE_CAMERA)
    film, _ = _render(scene, camera, samples=16, use_nee=False)
    img = film.mean()[_sphere_mask(camera)]
    # a shading normal tilted from the facet loses the directions below the facet: a small, bounded loss
    assert abs(img.mean() - 0.8) < 0.004 and img.max() <= 0.8 + 1e-9


@pytest.mark.parametrize("tilt_deg", [80.0, 180.0])
def test_shading_normals_never_leak_light_through_the_surface(tilt_deg):
    """A floor whose shading normals tilt 80 degrees (or point opposite the geometric normal), lit only from
    below: the top side must stay exactly black."""
    from engine_core import Materials, Scene
    floor = np.array([[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]], np.float64)
    lamp = np.array([[-1, -1, -0.5], [1, -1, -0.5], [1, 1, -0.5], [-1, 1, -0.5]], np.float64)
    tri = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    tilted = np.array([np.sin(np.radians(tilt_deg)), 0.0, np.cos(np.radians(tilt_deg))])
    normals = np.zeros((4, 3, 3))
    normals[:2] = tilted
    normals[2:] = (0, 0, 1)
    mats = Materials(albedo=[[0.9] * 3, [0.0] * 3], emission=[[0.0] * 3, [5.0] * 3])
    scene = Scene(np.concatenate([floor, lamp]), tri, np.array([0, 0, 1, 1]), mats, normals=normals)
    camera = look_at_camera(eye=(0, -1, 1.5), target=(0, 0, 0), half_width=0.3, size=(16, 16))
    for use_nee in (True, False):
        film, _ = _render(scene, camera, samples=16, use_nee=use_nee)
        assert film.mean().max() == 0.0


def test_strategies_agree_per_pixel_on_veach_scene():
    """BSDF sampling alone, light sampling alone and their MIS combination estimate the same image (Welch test per
    4x4 block, Šidák-corrected, >= 99.75 % pass) and MIS is never much worse than the better single strategy.

    Veach's scene: GGX plates alpha 0.02..0.3 under lights of size 0.1..0.8. Single strategies are heavy-tailed in
    their bad corner (BSDF sampling a small light from a rough plate), where a finite run's variance estimate reads
    ~0; the test's floor, 0.5 % of the brightest block, covers those blocks (measured: without it 2 blocks of 96
    fail at 1024 spp, both dimmer than 0.4 % of the maximum)."""
    from statistics import NormalDist
    from analytic_scenes import veach_scene
    eye = (0.0, -2.0, 4.5)
    scene = veach_scene((0.02, 0.05, 0.1, 0.3), (0.1, 0.2, 0.4, 0.8), eye=eye)
    camera = look_at_camera(eye=eye, target=(0, 0.1, 0.0), half_width=0.5, size=(48, 32))
    films = {
        "bsdf": _render(scene, camera, samples=1024, max_bounces=1, use_nee=False, stratified=False)[0],
        "light": _render(scene, camera, samples=256, max_bounces=1, strategy="LIGHT", stratified=False)[0],
        "mis": _render(scene, camera, samples=256, max_bounces=1, stratified=False)[0],
    }

    def blocks(a, k=4):
        h, w, c = a.shape
        return a.reshape(h // k, k, w // k, k, c).mean(axis=(1, 3))

    est = {k: blocks(f.mean()) for k, f in films.items()}
    var = {k: blocks(f.std_error() ** 2) / 16.0 for k, f in films.items()}
    assert est["mis"].max() > 0.1 and np.mean(est["mis"][..., 0] > 1e-3) > 0.3      # highlights in view
    z_crit = NormalDist().inv_cdf(1.0 - (1.0 - 0.99 ** (1.0 / est["mis"].size)) / 2.0)
    floor = (5e-3 * est["mis"].max()) ** 2

    def agree(a, b, var_a, var_b):
        z = np.abs(a - b) / np.sqrt(var_a + var_b + floor)
        return np.mean(np.all(z < z_crit, axis=2))

    for a, b in (("bsdf", "mis"), ("light", "mis"), ("bsdf", "light")):
        rate = agree(est[a], est[b], var[a], var[b])
        assert rate >= 0.9975, (a, b, rate)
    # per sample, MIS is at most twice the better strategy's variance (BSDF's is scaled back to 256 spp)
    best_single = np.minimum(var["bsdf"] * 4.0, var["light"]).mean()
    assert var["mis"].mean() <= 2.0 * best_single, (var["mis"].mean(), best_single)
    # negative control: counting the light strategy's share twice (no MIS weight) is detected
    assert agree(est["mis"] + 0.5 * est["light"], est["bsdf"], var["mis"], var["bsdf"]) < 0.9975


def test_whitted_follows_mirrors_that_direct_does_not():
    """A mirror facing a lit floor: DIRECT (terms i <= 1) sees the floor's direct light only in the open, WHITTED
    also through the mirror (a delta chain ending at the floor's direct light), PATH adds the rest."""
    from engine_core import Materials, Scene
    base = floor_and_light_scene()
    mirror = np.array([[0.6, -1.0, 0.0], [0.6, 1.0, 0.0], [0.6, 1.0, 1.5], [0.6, -1.0, 1.5]])
    positions = np.concatenate([base.positions, mirror])
    triangles = np.concatenate([base.triangles, [[8, 9, 10], [8, 10, 11]]])
    m = base.materials
    mats = Materials(albedo=np.vstack([m.albedo, [0, 0, 0]]), emission=np.vstack([m.emission, [0, 0, 0]]),
                     metal_f0=[[0, 0, 0], [0, 0, 0], [1, 1, 1]], metal_f90=[[0, 0, 0], [0, 0, 0], [1, 1, 1]],
                     metal_alpha=[0.25, 0.25, 0.0])
    scene = Scene(positions, triangles, np.concatenate([base.material_idx, [2, 2]]), mats)
    camera = look_at_camera(eye=(-1.0, -0.2, 0.8), target=(0.6, 0.0, 0.4), half_width=0.3, size=(16, 16))
    img = {e: _render(scene, camera, samples=64, estimator=e)[0].mean().mean() for e in ("DIRECT", "WHITTED", "PATH")}
    assert img["DIRECT"] < 0.5 * img["WHITTED"], img
    assert img["WHITTED"] <= img["PATH"] * 1.02, img
