"""Adaptive sampling (engine_core/adaptive.py): where the samples go, determinism, the stopping rule's measured bias,
and its gain over uniform sampling at an equal sample budget."""
import importlib
import threading
import time

import numpy as np
import pytest

from engine_core import RenderSettings, adaptive, render

render_module = importlib.import_module("engine_core.render")      # the module (the package exports the function)

from analytic_scenes import closed_box_scene, floor_and_light_scene, furnace_scene, look_at_camera, veach_scene

pytestmark = pytest.mark.usefixtures("backend_module")   # every render here on both backends (conftest.py)


def _box():
    return closed_box_scene(0.7, 0.3), look_at_camera(eye=(0.2, -0.3, 0.1), target=(0, 1, 0), half_width=0.9,
                                                      size=(24, 20))


def _adaptive(**kw):
    base = dict(samples=128, use_adaptive=True, adaptive_threshold=0.05)
    base.update(kw)
    return RenderSettings(**base)


def test_pilot_is_a_power_of_two_of_at_least_four():
    assert adaptive.pilot_samples(64) == 8 and adaptive.pilot_samples(1024) == 32
    assert adaptive.pilot_samples(4096, 5) == 8 and adaptive.pilot_samples(16, 1) == 4
    assert adaptive.pilot_samples(2) == 2                   # never above the cap


def test_split_waves_keeps_each_pixel_run_whole():
    pixels = np.array([9, 3, 7, 1, 5], np.int64)
    first = np.array([8, 8, 16, 4, 8], np.int64)
    count = np.array([8, 8, 16, 4, 3000], np.int64)
    got = list(adaptive.split_waves(pixels, first, count, target=10))
    assert sum(w.paths for w in got) == count.sum() and len(got) > 1
    seen = np.concatenate([w.pixels for w in got])
    assert sorted(seen) == sorted(pixels)                   # every run once, none split
    for w in got:
        assert np.all(np.diff(w.pixels) > 0)                 # raster order inside a wave


def test_same_seed_same_image_bit_for_bit_on_any_thread_count():
    scene, camera = _box()
    one, s1 = render(scene, camera, _adaptive(seed=3, threads=1, wave_size=1 << 12))
    two, s2 = render(scene, camera, _adaptive(seed=3, threads=2, wave_size=1 << 12))
    assert s1.adaptive_rounds > 1 and one.count.min() < one.count.max()       # it did adapt
    for name in ("sum", "sum_sq", "count", "batch_sum", "batch_count"):
        assert np.array_equal(getattr(one, name), getattr(two, name)), name
    other, _ = render(scene, camera, _adaptive(seed=4, threads=2, wave_size=1 << 12))
    assert not np.array_equal(one.count, other.count)        # the decisions do depend on the noise


def test_each_pixel_takes_consecutive_sample_indices(monkeypatch):
    """Every pixel's samples are 0 .. n-1 without gaps or repeats (so Owen-scrambled Sobol stays stratified), the
    counts are whole batches, and no pixel exceeds the cap or falls below the pilot."""
    runs = []
    real = render_module.trace_wave

    def spy(data, camera, settings, wave, **kw):
        runs.append((wave.pixels.copy(), wave.first.copy(), wave.count.copy()))
        return real(data, camera, settings, wave, **kw)
    monkeypatch.setattr(render_module, "trace_wave", spy)
    scene, camera = _box()
    film, stats = render(scene, camera, _adaptive(seed=1, workers="THREADS"))   # the spy records in this process
    n = camera.width * camera.height
    taken = [[] for _ in range(n)]
    for pixels, first, count in runs:
        for p, f, c in zip(pixels.tolist(), first.tolist(), count.tolist()):
            taken[p].append((f, c))
    for p in range(n):
        runs_p = sorted(taken[p])
        assert runs_p[0][0] == 0
        assert all(a[0] + a[1] == b[0] for a, b in zip(runs_p, runs_p[1:])), runs_p
        assert runs_p[-1][0] + runs_p[-1][1] == film.count[p]
    assert np.all(film.count % 2 == 0) and np.all(film.batch_count[:, 0] == film.batch_count[:, 1])
    assert film.count.min() >= adaptive.pilot_samples(128) and film.count.max() <= 128
    assert stats.paths == film.count.sum() and stats.samples_max == film.count.max()


def test_noise_free_pixels_stop_after_the_pilot_and_noisy_ones_get_more():
    """Furnace (a Lambertian sphere under a constant world): the background is exact from the first sample, so it
    stops at the pilot; the sphere's pixels, noisy under next-event estimation, take the rest."""
    from engine_core import Scene
    from engine_core.lights.world import build_world
    base = furnace_scene(0.8)
    scene = Scene(base.positions, base.triangles, base.material_idx, base.materials,
                  world=build_world([0, 0, 0], np.ones((8, 16, 3))))
    camera = look_at_camera(eye=(0, -4, 0), target=(0, 0, 0), half_width=0.6, size=(24, 24))
    film, stats = render(scene, camera, _adaptive(samples=256, adaptive_threshold=0.002, seed=2))
    count = film.count.reshape(24, 24)
    corner = count[:3, :3]
    assert np.all(corner == adaptive.pilot_samples(256))
    assert count[12, 12] > 4 * corner.max()
    assert stats.adaptive_rounds >= 2 and stats.pixels == 576


def test_threshold_is_met_or_the_cap_is_reached():
    scene, camera = _box()
    film, stats = render(scene, camera, _adaptive(samples=512, adaptive_threshold=0.04, seed=5))
    r = adaptive.relative_error(film)
    at_cap = film.count >= 512
    assert np.all((r <= 0.04) | at_cap)
    assert stats.adaptive_active == 0 and stats.adaptive_capped == int(np.sum((r > 0.04) & at_cap))
    assert stats.adaptive_converged == (stats.adaptive_capped == 0)


def test_time_limit_and_cancel_still_stop_an_adaptive_render():
    scene, camera = _box()
    start = time.perf_counter()
    film, stats = render(scene, camera, _adaptive(samples=1 << 20, adaptive_threshold=1e-6, time_limit=0.5,
                                                  wave_size=1 << 10))
    assert time.perf_counter() - start < 5.0 and not stats.cancelled
    assert 0 < stats.paths < (1 << 20) * camera.width * camera.height
    calls = []
    film, stats = render(scene, camera, _adaptive(samples=1 << 20, adaptive_threshold=1e-6, wave_size=1 << 10),
                         should_stop=lambda: calls.append(0) or len(calls) > 5)
    assert stats.cancelled and np.all(np.isfinite(film.mean()))
    assert not [t for t in threading.enumerate() if t.name.startswith("kajiya")]


def test_image_noise_halt_still_works_under_adaptive_sampling():
    """noise_threshold (the whole image's relative error) is checked after every adaptive round too."""
    scene, camera = _box()
    film, stats = render(scene, camera, _adaptive(samples=4096, adaptive_threshold=1e-4, noise_threshold=0.03,
                                                  seed=4))
    assert stats.converged and stats.relative_error <= 0.03 and film.count.max() < 4096


def test_progress_reports_the_adaptive_state():
    scene, camera = _box()
    seen = []
    render(scene, camera, _adaptive(seed=1), on_progress=lambda film, f, stats: seen.append((f, stats.adaptive_rounds)),
           progress_interval=0.0)
    fractions = [f for f, _ in seen]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0 and seen[-1][1] >= 1


# --- the stopping rule's bias -------------------------------------------------------------------------------------
#
# The skewed case: a floor lit by a small lamp, estimated by BSDF sampling alone, so a floor sample is 0 unless it
# happens to hit the lamp; a pixel whose pilot saw few hits looks quiet and may stop low. K seeds of the adaptive
# render against a low-noise reference of the same scene (next-event estimation, 1024 spp). Measured with the
# default rule (3x3 window, pilot 16, threshold 0.1, cap 256, K = 32): image-mean bias -0.50 % +- 0.14 %, summed
# per-pixel bias^2 / variance +0.001; the pixel-alone rule (window 0): -9.5 % +- 0.45 %, +0.049.

BIAS_K = 32


@pytest.fixture(scope="module")
def skewed(backend_module):
    camera = look_at_camera(eye=(0, -1.5, 0.9), target=(0, 0, 0), half_width=0.5, size=(24, 24))
    scene = floor_and_light_scene(radiance=2.5, light_half=0.2, height=0.5)
    ref, _ = render(scene, camera, RenderSettings(samples=1024, seed=1000))
    return scene, camera, ref.mean()


def _bias(skewed, **kw):
    """(image-mean relative bias, its standard error over the K seeds, sum of bias^2 / sum of variance)."""
    scene, camera, ref = skewed
    x = np.array([render(scene, camera, _adaptive(samples=256, adaptive_threshold=0.1, use_nee=False, seed=k,
                                                  **kw))[0].mean() for k in range(BIAS_K)])
    means = x.mean(axis=(1, 2, 3))
    bias, bias_se = means.mean() / ref.mean() - 1.0, means.std(ddof=1) / np.sqrt(BIAS_K) / ref.mean()
    var = x.var(axis=0, ddof=1)
    bias2 = (x.mean(axis=0) - ref) ** 2 - var / BIAS_K        # unbiased per-pixel estimate of bias^2
    return bias, bias_se, bias2.sum() / var.sum()


def test_stopping_rule_bias_is_small_and_measured(skewed):
    bias, bias_se, ratio = _bias(skewed)
    # measured -0.50 % +- 0.14 % and +0.001; a bias bug of 2 % or more fails (the control below gives -9.5 %)
    assert abs(bias) < 0.015, (bias, bias_se)
    assert ratio < 0.02, ratio


def test_pixel_alone_stopping_rule_is_visibly_biased(skewed):
    # negative control: the same test on the rule without the window (each pixel judged on its own two batches)
    bias, bias_se, ratio = _bias(skewed, adaptive_radius=0)
    assert bias < -0.015 and ratio > 0.02, (bias, bias_se, ratio)


# --- equal-budget gain --------------------------------------------------------------------------------------------

def test_adaptive_beats_uniform_at_an_equal_sample_budget():
    """Veach's MIS scene (glossy plates, four lights, black background: noise anything but uniform). Adaptive
    sampling at threshold 0.1 against uniform sampling given at least as many samples: relMSE =
    mean((x - r)^2 / (r^2 + 0.01)) against a 2048-spp render, over 2 seeds. Measured: 3.5x lower (2.8x over seeds
    3-6), adaptive at 37 spp on average."""
    eye = (0.0, -4.0, 2.5)
    scene = veach_scene((0.02, 0.05, 0.1, 0.3), (0.1, 0.2, 0.4, 0.8), eye=eye)
    camera = look_at_camera(eye=eye, target=(0, 0.1, 0.0), half_width=0.5, size=(48, 32))
    ref = render(scene, camera, RenderSettings(samples=2048, max_bounces=1, seed=999))[0].mean()

    def rel_mse(settings):
        films = [render(scene, camera, settings(seed))[0] for seed in (1, 2)]
        err = np.mean([np.mean((f.mean() - ref) ** 2 / (ref ** 2 + 0.01)) for f in films])
        return err, np.mean([f.count.mean() for f in films])
    err_a, spp_a = rel_mse(lambda s: _adaptive(samples=256, adaptive_threshold=0.1, max_bounces=1, seed=s))
    spp_u = int(np.ceil(spp_a))
    err_u, _ = rel_mse(lambda s: RenderSettings(samples=spp_u, max_bounces=1, seed=s))
    assert err_u / err_a > 1.5, (err_u, err_a, spp_a)
