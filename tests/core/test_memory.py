"""Waves are capped: peak memory beyond the film does not grow with resolution."""
import importlib
import tracemalloc

import numpy as np

from engine_core import RenderSettings, render

from analytic_scenes import floor_and_light_scene, look_at_camera


def _peak_beyond_film(size, samples=1):
    """Traced peak memory of a render beyond its film, on the backend the test fixture chose."""
    camera = look_at_camera(eye=(0, -1.5, 1.2), target=(0, 0, 0), half_width=0.5, size=size)
    scene = floor_and_light_scene()
    settings = RenderSettings(samples=samples, wave_size=1 << 12, threads=2, workers="THREADS")  # one address space
    tracemalloc.start()
    film, _ = render(scene, camera, settings)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    film_bytes = film.sum.nbytes + film.sum_sq.nbytes + film.count.nbytes + film.batch_sum.nbytes \
        + film.batch_count.nbytes
    return peak - film_bytes, film_bytes


def test_peak_memory_flat_in_resolution(backend):
    # a wave is 4096 paths on the NumPy core, REFILL_WAVES x 4096 (its slots refilled) on the compiled backend
    render_module = importlib.import_module("engine_core.render")
    wave = 4096 * (render_module.REFILL_WAVES if backend == "COMPILED" else 1)
    side = int(np.sqrt(wave))
    small, _ = _peak_beyond_film((side, side), render_module.MIN_WAVES)   # the fewest waves of a full size
    large, film = _peak_beyond_film((512, 512))       # 262144 pixels: many waves
    assert film > 10 * 2 ** 20
    # measured: the large render's working set beyond its film stays within a few MB of the small one's
    assert large < 2.0 * small + 4 * 2 ** 20, (small, large)
    per_path = small / wave
    assert per_path < 16 * 1024, per_path             # bytes per path in flight, all waves in flight included
