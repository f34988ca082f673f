"""The same scene at scales 1e-4 .. 1e6 renders the same image: no acne, no light through a gap of 1e-3 x scale."""
import numpy as np
import pytest

from engine_core import Camera, Materials, RenderSettings, Scene, render

from analytic_scenes import cube, floor_and_light_scene, look_at_camera

pytestmark = pytest.mark.usefixtures("backend_module")   # every render here on both backends (conftest.py)

SCALES = [1e-4, 1e-2, 1.0, 1e2, 1e4, 1e6]


def _scaled_camera(camera, s, offset):
    m = camera.world_from_camera.copy()
    m[:3, 3] = m[:3, 3] * s + offset
    return Camera(m, camera.frame, camera.width, camera.height)


def _lit_floor(s, offset):
    base = floor_and_light_scene(light_half=0.3, height=0.8)
    blocker = np.array([[-0.2, -0.2, 0.4], [0.2, -0.2, 0.4], [0.2, 0.2, 0.4], [-0.2, 0.2, 0.4]])
    positions = np.concatenate([base.positions, blocker]) * s + offset
    triangles = np.concatenate([base.triangles, [[8, 9, 10], [8, 10, 11]]])
    return Scene(positions, triangles, np.concatenate([base.material_idx, [0, 0]]), base.materials)


@pytest.fixture(scope="module")
def reference_floor(backend_module):
    camera = look_at_camera(eye=(0, -1.6, 1.4), target=(0, 0, 0), half_width=0.6, size=(32, 32))
    film, _ = render(_lit_floor(1.0, 0.0), camera, RenderSettings(samples=8, seed=1))
    return camera, film.mean()


@pytest.mark.parametrize("s", SCALES)
def test_lit_floor_with_a_shadow_is_the_same_at_every_scale(reference_floor, s):
    """Radiance is scale-invariant; far from the origin (1e6 x scale away) the camera-relative frame keeps it."""
    camera, ref = reference_floor
    offset = np.array([3.0, -2.0, 1.0]) * s * 1e3 if s >= 1.0 else 0.0     # also far from the world origin
    film, _ = render(_lit_floor(s, offset), _scaled_camera(camera, s, offset), RenderSettings(samples=8, seed=1))
    img = film.mean()
    assert np.all(np.isfinite(img))
    lit = ref > 0.05 * ref.max()
    rel = np.abs(img[lit] - ref[lit]) / ref[lit]
    # acne would darken pixels; the same samples give the same image up to float32 geometry rounding
    assert np.mean(rel < 1e-3) > 0.995 and np.median(rel) < 1e-5, (np.mean(rel < 1e-3), np.median(rel))


@pytest.mark.parametrize("s", SCALES)
def test_no_light_through_a_gap_of_a_thousandth(s):
    """The camera inside a closed box whose walls are two shells 1e-3 x scale apart, a bright lamp outside both:
    the inside stays exactly black (no spawned ray starts beyond a wall)."""
    v_in, t_in = cube(1.0)
    v_out, t_out = cube(1.0 + 1e-3)
    lamp = np.array([[-0.5, -0.5, 1.5], [0.5, -0.5, 1.5], [0.5, 0.5, 1.5], [-0.5, 0.5, 1.5]])
    positions = np.concatenate([v_in, v_out, lamp]) * s
    triangles = np.concatenate([t_in, t_out + 8, [[16, 17, 18], [16, 18, 19]]])
    material_idx = np.array([0] * 24 + [1, 1])
    mats = Materials(albedo=[[0.9] * 3, [0.0] * 3], emission=[[0.0] * 3, [50.0] * 3])
    scene = Scene(positions, triangles, material_idx, mats, world_radiance=[1.0, 1.0, 1.0])
    camera = look_at_camera(eye=np.array([0.3, -0.2, -0.4]) * s, target=np.array([0.0, 0.0, 1.0]) * s,
                            half_width=0.9, size=(24, 24))
    film, _ = render(scene, camera, RenderSettings(samples=16, seed=2))
    assert film.mean().max() == 0.0, film.mean().max()


def test_gap_test_detects_rays_spawned_beyond_the_wall(monkeypatch):
    # negative control: spawning 1 % of |p| on the wrong side of the surface puts rays outside both shells
    from engine_core import geometry

    def wrong_side(p, offset, ng, w):
        side = -np.sign(np.sum(ng * w, axis=1))[:, None]           # away from the side the ray leaves on
        return (p + side * 1e-2 * np.abs(p).max(axis=1)[:, None] * ng).astype(np.float32)
    monkeypatch.setattr(geometry, "spawn_origin", wrong_side)
    monkeypatch.setenv("KAJIYA_BACKEND", "NUMPY")           # the patch is the NumPy core's
    with pytest.raises(AssertionError):
        test_no_light_through_a_gap_of_a_thousandth(1.0)
