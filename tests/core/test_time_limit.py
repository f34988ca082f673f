"""A time limit against whole waves: the NumPy core's waves cannot stop early (their camera paths all start at once),
so the render loop starts a wave only if it is due to end by the deadline. (The compiled backend's waves stop
refilling at the deadline instead: test_render_loop.py and the speed benchmark's 10 s render.) Either way the limit
applies only once every pixel has its first sample: the opening waves always run."""
import importlib
import time

import numpy as np
import pytest

from engine_core import RenderSettings, render

from analytic_scenes import closed_box_scene, furnace_scene, look_at_camera

render_module = importlib.import_module("engine_core.render")      # the module (the package exports the function)

WAVE_SECONDS = 0.4


def _slow_waves(monkeypatch):
    """Every wave takes at least WAVE_SECONDS in its worker (a tiny image: the physics takes milliseconds), so the
    timing below does not hang on this machine's speed."""
    real = render_module.trace_wave

    def slow(*args, **kwargs):
        began = time.perf_counter()
        result = real(*args, **kwargs)
        time.sleep(max(0.0, WAVE_SECONDS - (time.perf_counter() - began)))
        result.seconds = time.perf_counter() - began
        return result
    monkeypatch.setattr(render_module, "trace_wave", slow)


def test_numpy_render_starts_no_wave_that_would_end_past_the_limit(monkeypatch):
    """Two workers, 0.4 s waves, a 1.0 s limit: two rounds end at 0.8 s and a third would end at 1.2 s, so the
    render ends at about 0.8 s. It used to start the third round and end at 1.2 s."""
    _slow_waves(monkeypatch)
    scene, camera = furnace_scene(), look_at_camera(eye=(0, -4, 0), target=(0, 0, 0), size=(8, 8))
    film, stats = render(scene, camera, RenderSettings(samples=1 << 16, time_limit=1.0, threads=2,
                                                        wave_size=64, backend="NUMPY"))
    assert stats.backend == "NUMPY"
    settings = RenderSettings(samples=1 << 16, wave_size=64, threads=2)
    planned = render_module.waves(64, 1 << 16, render_module._wave_paths(settings, camera, "NUMPY"),
                                  single_first=True)               # a limit's plan: the first sample alone first
    first_four = [next(planned) for _ in range(4)]
    spp = sum(int(w.count[0]) for w in first_four)
    assert stats.paths == 64 * spp, (stats.paths, spp)      # two rounds of two, no third (the old loop: 6 waves)
    assert np.all(film.count == spp)
    assert stats.seconds < 1.0 + WAVE_SECONDS, stats.seconds        # loose: the path count above is the rule


@pytest.mark.parametrize("pending, seconds, expect", [(0, 0.0, True), (0, 1.0, True), (3, 1.0, True),
                                                      (4, 1.0, False), (0, 3.0, False)])
def test_a_wave_starts_only_if_due_to_end_in_time(pending, seconds, expect):
    """Two workers, 2.5 s left, 1 s waves: a wave behind three others runs in the second round and ends by 2 s, one
    behind four would end by 3 s; a 3 s wave cannot end in time at all; with no estimate yet a wave starts."""
    deadline = time.perf_counter() + 2.5
    assert render_module._ends_in_time(pending, 2, seconds, deadline) is expect


def test_without_an_estimate_no_wave_starts_past_the_deadline():
    """Before any wave has ended there is no estimate: a wave starts while the deadline is ahead, not after it."""
    assert render_module._ends_in_time(3, 2, 0.0, time.perf_counter() + 1.0)
    assert not render_module._ends_in_time(0, 2, 0.0, time.perf_counter() - 1e-3)


@pytest.mark.parametrize("n_pixels", [64, 4096, 5000])
def test_the_opening_pass_is_one_sample(n_pixels):
    """Under a time limit a small image's first wave is its first sample alone (the limit waits for that wave,
    not for the block of samples a wave of that image would otherwise hold), and the waves still cover every
    sample of every pixel once."""
    plain = list(render_module.waves(n_pixels, 64, 4096))
    timed = list(render_module.waves(n_pixels, 64, 4096, single_first=True))
    opening = [w for w in timed if np.any(w.first == 0)]
    assert all(int(w.count.max()) == 1 for w in opening)
    assert sum(len(w.pixels) for w in opening) == n_pixels
    if n_pixels < 4096:
        assert int(plain[0].count.max()) > 1                     # the premise: a block of samples otherwise
    for ws in (plain, timed):
        covered = np.zeros((n_pixels, 64), int)
        for w in ws:                                             # a handful of waves, each a block of samples
            for k in range(int(w.count.max())):
                covered[w.pixels, w.first + k] += 1
        assert np.all(covered == 1)


def test_a_limit_that_does_not_run_out_changes_no_bit(backend):
    """The opening wave split off by a time limit (waves(single_first)) leaves the film's sums bit for bit as
    without a limit: they follow the summation tree (film.py), whatever the waves."""
    scene = closed_box_scene(0.7, 0.3)                          # every sample noisy: a changed sum order shows
    camera = look_at_camera(eye=(0.2, -0.3, 0.1), target=(0, 1, 0), half_width=0.9, size=(16, 16))
    base = dict(samples=32, seed=4, wave_size=1 << 14, threads=2)
    free, _ = render(scene, camera, RenderSettings(**base))
    timed, stats = render(scene, camera, RenderSettings(time_limit=1e6, **base))
    assert stats.paths == 32 * 256
    np.testing.assert_array_equal(timed.sum, free.sum)
    np.testing.assert_array_equal(timed.sum_sq, free.sum_sq)
    np.testing.assert_array_equal(timed.count, free.count)


@pytest.mark.parametrize("limit, threads, adaptive", [(1e-9, 2, False), (0.5, 1, False), (1e-9, 2, True)])
def test_a_limit_shorter_than_one_pass_renders_the_pass(backend, monkeypatch, limit, threads, adaptive):
    """A limit that runs out before every pixel has a sample still renders every pixel's first sample: a 64x64 pass
    is four 0.4 s waves of 1024 paths, 0.8 s on two workers and 1.6 s on one, past a 1e-9 s or a 0.5 s limit (Cycles
    checks its limit after a pass of samples too). It used to stop there: no path at all at 1e-9 s, and at 0.5 s on
    one worker the waves not yet started, their pixels black."""
    _slow_waves(monkeypatch)
    scene, camera = furnace_scene(), look_at_camera(eye=(0, -4, 0), target=(0, 0, 0), size=(64, 64))
    settings = RenderSettings(samples=1 << 16, time_limit=limit, threads=threads, wave_size=256,
                              use_adaptive=adaptive)
    film, stats = render(scene, camera, settings)
    n_pixels = camera.width * camera.height
    pass_waves = list(render_module.waves(n_pixels, 1, render_module._wave_paths(settings, camera, stats.backend)))
    assert len(pass_waves) == 4                                    # the premise: a pass of four waves
    assert film.count.min() >= 1, np.bincount(film.count)
    assert np.isfinite(film.mean()).all() and film.mean().min() > 0
    # then the limit holds: NumPy starts no wave past the pass (none is due to end in time); the compiled waves
    # that started meanwhile stop refilling once the pass is in
    if stats.backend == "NUMPY" and not adaptive:
        assert stats.paths == n_pixels and np.all(film.count == 1)
    assert stats.paths <= 3 * n_pixels, stats.paths
