"""The NaN firewall: non-finite samples are counted exactly, dropped per pixel, never reach the film or Embree."""
import numpy as np
import pytest

import importlib
import importlib.util

render_module = importlib.import_module("engine_core.render")   # the package exports a function of that name
# (the injection counters live in this process: the renders below trace on threads, workers="THREADS")
from engine_core import DebugSwitches, RenderSettings, render
from engine_core.render import NonFiniteSample

from analytic_scenes import closed_box_scene, look_at_camera

render_module = importlib.import_module("engine_core.render")   # the package exports a function of that name
# (the injection counters live in this process: the renders below trace on threads, workers="THREADS")


def _poisoned_generate_rays(every=7):
    real = render_module.camera_rays
    injected = []

    def generate(camera, pixel, u_film, origin):
        o, d, t_max, inside = real(camera, pixel, u_film, origin)
        bad = (pixel % every == 0) & (u_film[:, 0] < 0.5)        # about half the samples of every 7th pixel
        d = d.copy()
        d[bad] = np.nan
        injected.append(int(bad.sum()))
        return o, d, t_max, inside
    return generate, injected


def _patch_camera_rays(monkeypatch, generate):
    """Both backends' camera rays: the NumPy core's in render.py, the compiled one's refills in kernels/path.py."""
    monkeypatch.setattr(render_module, "camera_rays", generate)
    if importlib.util.find_spec("numba") is not None:     # the compiled backend's refills through that camera too
        kernel_path = importlib.import_module("engine_core.kernels.path")
        monkeypatch.setattr(kernel_path, "camera_rays", generate)
        monkeypatch.setattr(kernel_path.kcamera, "camera_tuple", lambda camera, origin: None)


@pytest.mark.usefixtures("backend")
def test_bad_samples_are_counted_exactly_and_dropped(monkeypatch):
    generate, injected = _poisoned_generate_rays()
    _patch_camera_rays(monkeypatch, generate)
    camera = look_at_camera(eye=(0, 0, 0), target=(0, 1, 0), half_width=0.9, size=(16, 16))
    film, stats = render(closed_box_scene(), camera, RenderSettings(samples=8, use_nee=False, rr_depth=1 << 30,
                                                                    max_bounces=2, workers="THREADS"))
    assert sum(injected) > 50
    assert stats.nan_samples == sum(injected)
    assert film.count.sum() == 16 * 16 * 8 - sum(injected)
    img = film.mean()
    assert np.all(np.isfinite(img))
    # the surviving samples still give the exact series value: dropped samples did not bias their pixels
    assert np.allclose(img[film.count.reshape(16, 16) > 0], 1.0 - 0.8 ** 4, atol=1e-12)
    assert stats.bad_rays == 0                                    # none reached Embree


@pytest.mark.usefixtures("backend")
def test_a_non_finite_camera_poisons_every_sample_and_nothing_reaches_embree():
    """A NaN in the camera's matrix: every camera ray non-finite (both backends' own camera code, the compiled
    one's included), each sample counted and dropped, the film finite and empty."""
    camera = look_at_camera(eye=(0, 0, 0), target=(0, 1, 0), half_width=0.9, size=(8, 8))
    camera.world_from_camera = camera.world_from_camera.copy()
    camera.world_from_camera[0, 0] = np.nan
    film, stats = render(closed_box_scene(), camera, RenderSettings(samples=4, workers="THREADS"))
    assert stats.nan_samples == 8 * 8 * 4
    assert film.count.sum() == 0 and np.all(np.isfinite(film.mean()))
    assert stats.bad_rays == 0


@pytest.mark.usefixtures("backend")
def test_debug_setting_raises_at_the_first_bad_sample(monkeypatch):
    generate, _ = _poisoned_generate_rays()
    _patch_camera_rays(monkeypatch, generate)
    camera = look_at_camera(eye=(0, 0, 0), target=(0, 1, 0), size=(8, 8))
    with pytest.raises(NonFiniteSample, match=r"at pixel \d+, sample \d+") as info:
        render(closed_box_scene(), camera, RenderSettings(samples=2, debug=DebugSwitches(nan=True), threads=1))
    pixel = int(str(info.value).split("at pixel ")[1].split(",")[0])
    assert pixel % 7 == 0                                         # one of the poisoned pixels


def test_non_finite_rays_never_reach_embree():
    from engine_core.accel import Accel
    from analytic_scenes import cube
    v, t = cube()
    accel = Accel(v, t, origin=np.zeros(3))
    o = np.array([[0, 0, 0], [np.nan, 0, 0], [0, 0, 0]], np.float32)
    d = np.array([[0, 0, 1], [0, 0, 1], [np.inf, 0, 0]], np.float32)
    hits = accel.intersect(o, d)
    assert hits.prim[0] >= 0 and hits.prim[1] == -1 and hits.prim[2] == -1
    assert accel.bad_rays == 2
    assert not accel.occluded(o, d, 10.0)[1:].any()


def test_one_bsdf_sample_in_ten_thousand_poisoned_is_counted_exactly(monkeypatch):
    from engine_core.bsdfs import principled
    from engine_core.integrators import path as path_module
    real = principled.sample
    injected = []

    def poisoned(rec, u_lobe, u):
        wi, weight, pdf, delta = real(rec, u_lobe, u)
        bad = u[:, 0] < 1e-4                                       # about one sample in ten thousand
        weight = weight.copy()
        weight[bad] = np.nan
        injected.append(int(bad.sum()))
        return wi, weight, pdf, delta
    monkeypatch.setattr(path_module.principled, "sample", poisoned)
    monkeypatch.setenv("KAJIYA_BACKEND", "NUMPY")           # the patch is the NumPy core's
    camera = look_at_camera(eye=(0, 0, 0), target=(0, 1, 0), half_width=0.9, size=(32, 32))
    film, stats = render(closed_box_scene(), camera, RenderSettings(samples=64, max_bounces=6, workers="THREADS"))
    assert sum(injected) > 10
    assert stats.nan_samples == sum(injected)       # a poisoned path dies at once: one poisoning per sample
    assert np.all(np.isfinite(film.mean()))
