"""The render loop: determinism, thread independence, cancellation, time limit, float64 film."""
import time

import pytest

import numpy as np

from engine_core import RenderSettings, render
from engine_core.film import Film

from analytic_scenes import closed_box_scene, furnace_scene, look_at_camera

pytestmark = pytest.mark.usefixtures("backend")   # every render here on both backends (conftest.py)


def _cornellish():
    """A closed box lit by its own emission, seen from inside: every pixel noisy under NEE + MIS."""
    return closed_box_scene(0.7, 0.3), look_at_camera(eye=(0.2, -0.3, 0.1), target=(0, 1, 0), half_width=0.9,
                                                      size=(48, 40))


def test_same_seed_same_image_bit_for_bit():
    scene, camera = _cornellish()
    a, _ = render(scene, camera, RenderSettings(samples=8, seed=3, wave_size=1 << 12))
    b, _ = render(scene, camera, RenderSettings(samples=8, seed=3, wave_size=1 << 12))
    assert np.array_equal(a.sum, b.sum) and np.array_equal(a.sum_sq, b.sum_sq)
    c, _ = render(scene, camera, RenderSettings(samples=8, seed=4, wave_size=1 << 12))
    assert not np.array_equal(a.sum, c.sum)        # the test can fail: another seed changes the noise


def test_image_independent_of_thread_count():
    scene, camera = _cornellish()
    one, _ = render(scene, camera, RenderSettings(samples=6, seed=1, threads=1, wave_size=1 << 11))
    two, _ = render(scene, camera, RenderSettings(samples=6, seed=1, threads=2, wave_size=1 << 11))
    assert np.array_equal(one.sum, two.sum)


def test_sample_values_independent_of_wave_size():
    """A path's estimate depends only on its (seed, pixel, sample) key, not on the wave it was traced in."""
    scene, camera = _cornellish()
    small, _ = render(scene, camera, RenderSettings(samples=1, seed=2, wave_size=97))
    large, _ = render(scene, camera, RenderSettings(samples=1, seed=2, wave_size=1 << 16))
    assert np.allclose(small.sum, large.sum, rtol=1e-12, atol=1e-15)


def test_cancel_returns_within_a_wave_and_normalises_per_pixel():
    scene, camera = _cornellish()
    calls = []

    def should_stop():
        calls.append(time.perf_counter())
        return len(calls) > 3

    start = time.perf_counter()
    film, stats = render(scene, camera, RenderSettings(samples=100000, wave_size=1 << 10, threads=2),
                         should_stop=should_stop)
    assert stats.cancelled
    assert time.perf_counter() - calls[-1] < 1.0
    assert 0 < film.count.sum() < 100000 * camera.width * camera.height
    img = film.mean()
    assert np.all(np.isfinite(img)) and img[film.count.reshape(img.shape[:2]) > 0].min() > 0
    # pixels may hold different sample counts; each is normalised by its own count
    assert np.all(img <= 1.0 / (1 - 0.7) * 3)
    assert time.perf_counter() - start < 30
    import threading
    assert not [t for t in threading.enumerate() if t.name.startswith("kajiya")]    # no worker left behind


def test_time_limit_stops_the_render():
    scene, camera = _cornellish()
    start = time.perf_counter()
    film, stats = render(scene, camera, RenderSettings(samples=1 << 20, time_limit=0.5, wave_size=1 << 10))
    assert time.perf_counter() - start < 5.0
    assert not stats.cancelled and 0 < stats.paths < (1 << 20) * camera.width * camera.height


def test_progress_reports_arrive():
    scene, camera = furnace_scene(), look_at_camera(eye=(0, -4, 0), target=(0, 0, 0), size=(16, 16))
    seen = []
    render(scene, camera, RenderSettings(samples=4), on_progress=lambda film, f, stats: seen.append(f),
           progress_interval=0.0)
    assert seen and seen[-1] == 1.0


def test_first_wave_is_shown_before_the_progress_interval():
    # time to first pixel: the first accumulated wave is reported at once, not after progress_interval
    scene, camera = furnace_scene(), look_at_camera(eye=(0, -4, 0), target=(0, 0, 0), size=(16, 16))
    seen = []
    render(scene, camera, RenderSettings(samples=64, wave_size=256),
           on_progress=lambda film, f, stats: seen.append((f, int(film.count.sum()))), progress_interval=1e9)
    assert len(seen) == 2                      # the first wave, then the end
    assert 0 < seen[0][0] < 1.0 and 0 < seen[0][1] < 64 * 256
    assert seen[-1] == (1.0, 64 * 256)


def test_film_accumulates_in_float64():
    film = Film(1, 1)
    for _ in range(64):
        film.add(slice(0, 1), np.full((1, 3), 0.1 * (1 << 19)), np.zeros((1, 3)), 1 << 19)
    # 2^25 samples of 0.1: float32 would stall at 0.0625 per sample
    assert abs(film.mean()[0, 0, 0] - 0.1) < 1e-12


def test_std_error_of_constant_is_zero_and_of_known_variance_is_right():
    film = Film(2, 1)
    x = np.array([0.0, 1.0] * 50)                        # mean 0.5, sample variance 0.2525..
    film.add(slice(1, 2), np.full((1, 3), x.sum()), np.full((1, 3), (x * x).sum()), len(x))
    film.add(slice(0, 1), np.full((1, 3), 0.3 * 100), np.full((1, 3), 0.09 * 100), 100)
    se = film.std_error()
    assert np.allclose(se[0, 0], 0.0, atol=1e-9)
    assert np.allclose(se[0, 1], np.sqrt(x.var(ddof=1) / len(x)))


def test_noise_threshold_halts_at_the_target_and_predicts_the_cost():
    """Halting on a target relative error: the render stops once the calibrated estimate meets it, with fewer
    samples than allowed; the true relative error (against an 8x longer render) is near the target, and the
    pilot's prediction of the samples needed (error ~ 1/sqrt(n)) is within a factor 2."""
    scene, camera = _cornellish()
    target = 0.03
    film, stats = render(scene, camera, RenderSettings(samples=4096, noise_threshold=target, seed=4))
    assert stats.converged and film.samples_min < 4096
    assert stats.relative_error <= target
    ref, _ = render(scene, camera, RenderSettings(samples=8 * film.samples_min, seed=99))
    true_rel = np.sqrt(np.mean((film.mean() - ref.mean()) ** 2)) / np.mean(np.abs(ref.mean()))
    assert 0.5 * target < true_rel < 1.5 * target, true_rel
    assert 0.5 < stats.predicted_samples / film.samples_min < 2.0, (stats.predicted_samples, film.samples_min)


def _threads_and_processes_agree():
    """Render with threads and with forked processes; assert the same image, passes and counts. Returns the kind
    the PROCESSES request resolved to (run in a single-threaded interpreter where fork is allowed)."""
    from engine_core import workers
    kind = workers.resolve("PROCESSES", 2)
    if kind != "PROCESSES":
        return kind
    scene, camera = _cornellish()
    runs = {kind: render(scene, camera, RenderSettings(samples=4, threads=2, wave_size=1 << 10, seed=3,
                                                       workers=kind, bounce_passes=3))
            for kind in ("THREADS", "PROCESSES")}
    (film_t, stats_t), (film_p, stats_p) = runs["THREADS"], runs["PROCESSES"]
    assert np.array_equal(film_t.sum, film_p.sum) and np.array_equal(film_t.count, film_p.count)
    assert np.array_equal(film_t.passes["Bounce 1"], film_p.passes["Bounce 1"])
    assert stats_p.rays == stats_t.rays > 0 and stats_p.paths == stats_t.paths
    assert workers.resolve("AUTO", 1) == "THREADS"
    return kind


def test_forked_workers_give_the_same_image_and_counts_as_threads():
    """In a fresh interpreter that runs no other thread (no bpy; OpenBLAS told to start none), the only kind of
    process that may fork on every Python: processes and threads give the same image bit for bit."""
    import os
    import subprocess
    import sys
    from engine_core import workers
    if not sys.platform.startswith("linux"):
        pytest.skip("forked workers are Linux-only")
    here = os.path.dirname(os.path.abspath(__file__))
    code = ("import sys; sys.path[:0] = {paths!r}; import test_render_loop as t; "
            "print('KIND', t._threads_and_processes_agree())").format(
        paths=[here, os.path.dirname(here), os.path.dirname(os.path.dirname(here))])
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "KIND PROCESSES" in proc.stdout, proc.stdout + proc.stderr
    assert workers.resolve("AUTO", 2) in ("THREADS", "PROCESSES")


def test_no_fork_from_a_multithreaded_process_on_python_312():
    """Python >= 3.12 warns that forking a multi-threaded process may deadlock the child: never do it there.
    This test process runs other threads (OpenBLAS, and bpy's when the add-on tests share it)."""
    import sys
    import threading
    from engine_core import workers
    keep = threading.Thread(target=threading.Event().wait, args=(5,), daemon=True)   # at least two threads
    keep.start()
    if sys.version_info >= (3, 12):
        assert not workers.fork_is_safe()
        assert workers.resolve("PROCESSES", 2) == workers.resolve("AUTO", 2) == "THREADS"
    else:
        assert workers.fork_is_safe() == sys.platform.startswith("linux")
