"""The compiled backend's wave bookkeeping: the rows of a wave and their per-pixel sums against the NumPy layout and
the film's pairwise tree bit for bit, and the workspace a wave's per-path arrays live in (reused wave after wave and
render after render) leaving no trace in any image or result."""
import contextlib
import importlib

import numpy as np
import pytest

pytest.importorskip("numba")

from engine_core import RenderSettings, render
from engine_core.adaptive import Wave
from engine_core.kernels import path as kpath
from engine_core.kernels import sums

from analytic_scenes import closed_box_scene, floor_and_light_scene, look_at_camera

render_module = importlib.import_module("engine_core.render")      # the module (the package exports the function)


def _spread_values(rng, shape):
    """Values over twenty decades and both signs, so that the order of the additions shows in the last bits."""
    return rng.standard_normal(shape) * 10.0 ** rng.uniform(-10, 10, shape)


@pytest.mark.parametrize("run", [1, 2, 4, 8, 64, 256])
@pytest.mark.parametrize("channels", [1, 3, 7])
def test_tree_sums_are_the_films_pairwise_sums_bit_for_bit(run, channels):
    rng = np.random.default_rng(run * 31 + channels)
    n_pix = 37
    x = _spread_values(rng, (n_pix * run, channels))
    for square in (False, True):
        ref = render_module._pairwise((x * x if square else x).reshape(n_pix, run, channels))
        np.testing.assert_array_equal(kpath.run_sums(x, run, square), ref)


def test_tree_sums_keep_non_finite_values_as_numpy_does():
    x = np.ones((16, 3))
    x[3, 0], x[9, 1], x[10, 1], x[12, 2] = np.nan, np.inf, -np.inf, np.inf
    ref = render_module._pairwise(x.reshape(2, 8, 3))
    np.testing.assert_array_equal(kpath.run_sums(x, 8), ref)


def test_tree_sums_control_another_order_differs():
    """The comparison above can fail: the same values added left to right give other last bits."""
    rng = np.random.default_rng(5)
    x = _spread_values(rng, (64 * 100, 3))
    sequential = np.cumsum(x.reshape(100, 64, 3), axis=1)[:, -1]
    assert not np.array_equal(kpath.run_sums(x, 64), sequential)


def test_wave_rows_match_the_numpy_layout():
    """Uneven runs (adaptive rounds), an empty run and sample indices past 2^32."""
    pixels = np.array([7, 3, 11, 0, 5], np.int64)
    first = np.array([0, 5, 1 << 33, 2, 9], np.int64)
    count = np.array([3, 1, 4, 0, 2], np.int64)
    start = np.cumsum(count) - count
    ref_pixel = np.repeat(pixels, count)
    ref_sample = (np.repeat(first - start, count) + np.arange(int(count.sum()))).astype(np.uint64)
    with kpath.workspace():
        pixel, sample = kpath.wave_rows(Wave(pixels, first, count))
        np.testing.assert_array_equal(pixel, ref_pixel)
        np.testing.assert_array_equal(sample, ref_sample)
        assert sample.dtype == np.uint64


def _fresh_workspaces(monkeypatch):
    """Every wave in memory of its own: each takes a new workspace and none is given back."""
    @contextlib.contextmanager
    def fresh():
        previous = getattr(kpath._THREAD, "workspace", None)
        kpath._THREAD.workspace = kpath._Workspace()
        try:
            yield kpath._THREAD.workspace
        finally:
            kpath._THREAD.workspace = previous
    monkeypatch.setattr(kpath, "workspace", fresh)


def _box():
    return closed_box_scene(0.7, 0.3), look_at_camera(eye=(0.2, -0.3, 0.1), target=(0, 1, 0), half_width=0.9,
                                                      size=(24, 20))


def _renders(settings_list):
    out = []
    for scene, camera, settings in settings_list:
        film, _ = render(scene, camera, settings)
        out.append((film.sum.copy(), {k: v.copy() for k, v in film.passes.items()}, film.count.copy()))
    return out


def test_reused_workspaces_change_no_image(monkeypatch):
    """Renders that reuse each other's workspaces (other sizes, other passes, fewer paths, another scene) give
    the images of renders that each allocated their own, bit for bit, on 1 and 2 threads."""
    box, box_cam = _box()
    floor = floor_and_light_scene()
    floor_cam = look_at_camera(eye=(0.0, -2.5, 1.5), target=(0, 0, 0), half_width=0.6, size=(16, 12))
    compiled = dict(backend="COMPILED", seed=9)
    sequence = [
        (box, box_cam, RenderSettings(samples=8, threads=2, wave_size=1 << 10, **compiled)),
        (box, box_cam, RenderSettings(samples=8, threads=2, wave_size=1 << 10, bounce_passes=3,
                                      aovs=("Depth", "Normal", "Emission"), **compiled)),
        (floor, floor_cam, RenderSettings(samples=4, threads=1, wave_size=1 << 8, **compiled)),
        (box, box_cam, RenderSettings(samples=3, threads=1, wave_size=1 << 12, error_batches=2, **compiled)),
        (box, box_cam, RenderSettings(samples=8, threads=2, wave_size=1 << 10, **compiled)),
    ]
    reused = _renders(sequence)
    _fresh_workspaces(monkeypatch)
    fresh = _renders(sequence)
    for k, ((a, pa, ca), (b, pb, cb)) in enumerate(zip(reused, fresh)):
        np.testing.assert_array_equal(a, b, err_msg=f"render {k}")
        np.testing.assert_array_equal(ca, cb, err_msg=f"render {k}")
        assert sorted(pa) == sorted(pb)
        for name in pa:
            np.testing.assert_array_equal(pa[name], pb[name], err_msg=f"render {k}, {name}")
    np.testing.assert_array_equal(reused[0][0], reused[4][0])
    assert sorted(reused[1][1]) == ["Bounce 0", "Bounce 1", "Bounce 2+", "Depth", "Emission", "Normal"]


@pytest.mark.parametrize("case", ["one pass", "several passes", "batches", "transparent", "adaptive"])
def test_wave_results_outlive_the_next_wave(case):
    """A WaveResult holds no view of the workspace: the next wave, in the same workspace, leaves it as it was. Each
    way a per-pixel sum is made: the compiled pass (one first-hit pass, a C-ordered column), NumPy's pairwise sums
    of a run of one (several first-hit passes: strided columns), error batches, Alpha, and adaptive rounds' uneven
    runs (reduceat)."""
    scene, camera = _box()
    options = dict(samples=1, backend="COMPILED", bounce_passes=2, seed=4, aovs=("Normal",))
    if case == "several passes":
        options["aovs"] = ("Depth", "Normal", "UV", "Position")
    if case == "batches":
        options["error_batches"] = 2
    if case == "transparent":
        options["transparent"] = True
    settings = RenderSettings(**options)
    prepared = render_module.prepare(scene, camera)
    assert render_module._backend(prepared, settings)[0] == "COMPILED"
    n = camera.width * camera.height
    count = np.where(np.arange(n) % 3 == 0, 3, 1) if case == "adaptive" else np.ones(n, np.int64)
    waves = [Wave(np.arange(n, dtype=np.int64), np.full(n, 4 * s, np.int64), count.astype(np.int64)) for s in (0, 1)]
    assert (render_module._tree_run(waves[0]) == 0) == (case == "adaptive")
    kpath._IDLE.clear()
    first = render_module.trace_wave(prepared, camera, settings, waves[0])
    fields = ("L_sum", "L_sq_sum", "count", "batch_sum", "batch_count")
    kept = {name: np.array(getattr(first, name)) for name in fields}
    kept.update({name: np.array(v) for name, v in first.passes.items()})
    assert len(kpath._IDLE) == 1                                     # the second wave takes the same workspace
    second = render_module.trace_wave(prepared, camera, settings, waves[1])
    assert not np.array_equal(second.L_sum, kept["L_sum"])          # another sample: the control
    for name, value in kept.items():
        now = getattr(first, name) if name in fields else first.passes[name]
        np.testing.assert_array_equal(now, value, err_msg=name)


def test_idle_workspaces_are_kept_per_worker_then_trimmed():
    """Four waves at once leave four idle workspaces, taken again by the next four; a finished render leaves at most
    KEEP_IDLE behind, however many threads it ran."""
    kpath._IDLE.clear()
    with kpath.workspace() as a, kpath.workspace() as b, kpath.workspace() as c, kpath.workspace() as d:
        pass
    assert len(kpath._IDLE) == 4
    with kpath.workspace() as e, kpath.workspace() as f, kpath.workspace() as g, kpath.workspace() as h:
        assert {id(x) for x in (e, f, g, h)} == {id(x) for x in (a, b, c, d)} and not kpath._IDLE
    scene, camera = _box()
    render(scene, camera, RenderSettings(samples=8, threads=4, backend="COMPILED", wave_size=1 << 8))
    assert len(kpath._IDLE) == kpath.KEEP_IDLE


def test_tree_sums_kernel_takes_a_scratch_per_call():
    """The scratch is the caller's: two calls with their own give the same sums (no state kept between calls)."""
    x = np.arange(48.0).reshape(16, 3)
    a, b = np.empty((2, 3)), np.empty((2, 3))
    sums.tree_sums(x, 8, False, a, np.full(64, np.nan))
    sums.tree_sums(x, 8, False, b, np.zeros(64))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, x.reshape(2, 8, 3).sum(axis=1))


def test_release_lets_go_of_the_idle_workspaces():
    """engine_core.release_kernel_memory (the add-on calls it when it is unregistered) empties the idle pool."""
    from engine_core import release_kernel_memory
    with kpath.workspace():
        pass
    assert kpath._IDLE
    release_kernel_memory()
    assert kpath._IDLE == []
