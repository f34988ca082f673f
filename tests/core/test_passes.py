"""Render passes from the core: the Neumann-series terms sum to Combined, first-hit data is right."""
import numpy as np
import pytest

from engine_core import RenderSettings, render
from engine_core.integrators.passes import AOV_CHANNELS, BACKGROUND_DEPTH, bounce_pass_names

from analytic_scenes import closed_box_scene, floor_and_light_scene, furnace_scene, look_at_camera

pytestmark = pytest.mark.usefixtures("backend")   # every render here on both backends (conftest.py)


@pytest.mark.parametrize("k", [1, 3, 5])
def test_bounce_passes_sum_to_combined(k):
    camera = look_at_camera(eye=(0.1, -0.2, 0.1), target=(0, 1, 0), half_width=0.9, size=(16, 12))
    film, _ = render(closed_box_scene(0.7, 0.3), camera, RenderSettings(samples=8, bounce_passes=k))
    names = bounce_pass_names(k)
    assert names[-1] == f"Bounce {k - 1}+" and len(names) == k
    total = sum(film.pass_mean(n) for n in names)
    assert np.allclose(total, film.mean(), rtol=1e-12, atol=1e-12)


def test_bounce_terms_are_the_neumann_series():
    """Closed box, BSDF sampling, no roulette: term i is exactly Le rho^i per pixel."""
    camera = look_at_camera(eye=(0, 0, 0), target=(0, 1, 0), half_width=0.9, size=(8, 8))
    film, _ = render(closed_box_scene(0.8, 0.2), camera,
                     RenderSettings(samples=1, max_bounces=3, use_nee=False, rr_depth=1 << 30, bounce_passes=6))
    for i in range(5):
        assert np.allclose(film.pass_mean(f"Bounce {i}"), 0.2 * 0.8 ** i, atol=1e-12), i
    assert np.allclose(film.pass_mean("Bounce 5+"), 0.0)             # max_bounces 3 keeps terms 0..4


def test_direct_estimator_leaves_higher_terms_empty():
    camera = look_at_camera(eye=(0, 0, 0), target=(0, 1, 0), half_width=0.9, size=(8, 8))
    film, _ = render(closed_box_scene(), camera, RenderSettings(samples=4, estimator="DIRECT", bounce_passes=4))
    assert np.all(film.pass_mean("Bounce 2") == 0) and np.all(film.pass_mean("Bounce 3+") == 0)
    assert film.pass_mean("Bounce 1").min() > 0


def test_first_hit_data_passes():
    camera = look_at_camera(eye=(0, -1.5, 1.2), target=(0, 0, 0), half_width=0.5, size=(16, 16))
    scene = floor_and_light_scene()
    film, _ = render(scene, camera, RenderSettings(samples=4, aovs=tuple(AOV_CHANNELS)))
    pos, nrm, depth = film.pass_mean("Position"), film.pass_mean("Normal"), film.pass_mean("Depth")[..., 0]
    # pixels wholly on the floor (silhouette pixels average hit and miss samples, as every pass does)
    floor = (np.abs(pos[..., 2]) < 1e-6) & (np.linalg.norm(nrm, axis=2) > 1 - 1e-9)
    assert floor.mean() > 0.5
    assert np.allclose(nrm[floor], [0, 0, 1], atol=1e-6)
    forward = -camera.world_from_camera[:3, 2]
    expected_depth = (pos[floor] - camera.position) @ forward
    assert np.allclose(depth[floor], expected_depth, rtol=1e-9)
    assert np.allclose(film.pass_mean("Diffuse Color")[floor], 0.8)
    assert np.allclose(film.pass_mean("Denoising Albedo")[floor], 0.8)


def test_environment_pass_and_background_depth():
    camera = look_at_camera(eye=(0, -4, 0), target=(0, 0, 0), half_width=0.5, size=(16, 16))
    film, _ = render(furnace_scene(0.5, world=2.0), camera,
                     RenderSettings(samples=2, aovs=("Environment", "Depth", "Emission")))
    env, depth = film.pass_mean("Environment"), film.pass_mean("Depth")[..., 0]
    sky = depth == BACKGROUND_DEPTH
    assert sky.any() and (~sky).any()
    assert np.allclose(env[sky], 2.0) and np.allclose(env[~sky & (depth < 10)], 0.0)
    assert np.all(film.pass_mean("Emission") == 0.0)
