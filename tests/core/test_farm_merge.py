"""Farm merge identity (issue 15): samples rendered in splits and merged give render()'s film bit for bit."""
import numpy as np
import pytest

from engine_core import RenderSettings, render
from engine_core import farm
from engine_core.film import Film
from engine_core.integrators.passes import AOV_CHANNELS
from engine_core.render import prepare, render_samples, tree_blocks

from analytic_scenes import floor_and_light_scene, look_at_camera

pytestmark = pytest.mark.usefixtures("backend")   # on both backends (conftest.py)

AOVS = tuple(AOV_CHANNELS)


def _setup(size=(12, 10), **kw):
    camera = look_at_camera(eye=(0, -1.5, 1.2), target=(0, 0, 0), half_width=0.5, size=size)
    settings = RenderSettings(samples=16, threads=2, seed=7, aovs=AOVS, bounce_passes=3, error_batches=2,
                              transparent=True, **kw)
    return floor_and_light_scene(), camera, settings


def _fields(film):
    out = {"sum": film.sum, "sum_sq": film.sum_sq, "count": film.count, "batch_sum": film.batch_sum,
           "batch_count": film.batch_count, "std_error": film.std_error()}
    out.update({"pass:" + n: v for n, v in film.passes.items()})
    return out


def _assert_same(a, b):
    fa, fb = _fields(a), _fields(b)
    assert sorted(fa) == sorted(fb)
    for name in fa:
        assert fa[name].dtype == fb[name].dtype and np.array_equal(fa[name], fb[name]), name


@pytest.mark.parametrize("cuts", [[(0, 8), (8, 16)], [(0, 5), (5, 11), (11, 16)]])
def test_splits_merge_to_one_render_bit_for_bit(cuts):
    scene, camera, settings = _setup()
    reference, _ = render(scene, camera, settings)
    assert len(reference.passes) >= len(AOVS) + 3      # every AOV, the bounce terms and Alpha
    prepared = prepare(scene, camera)
    results = []
    for s0, s1 in cuts:
        blocks = render_samples(prepared, camera, settings, s0, s1)
        results.append(farm.SplitResult(0, s0, s1, [(a, b, _fields(f)) for a, b, f in blocks]))
    merged = farm.merge(camera.width, camera.height, settings.error_batches, results[::-1])   # any order given
    _assert_same(merged, reference)


def test_large_image_waves_merge_bit_for_bit():
    """Images of more pixels than a wave: per-sample waves over pixel ranges; still exact."""
    scene, camera, settings = _setup(size=(40, 30), wave_size=256)
    reference, _ = render(scene, camera, settings)
    prepared = prepare(scene, camera)
    results = [farm.SplitResult(0, s0, s1, [(a, b, _fields(f)) for a, b, f in
                                            render_samples(prepared, camera, settings, s0, s1)])
               for s0, s1 in [(0, 8), (8, 16)]]
    _assert_same(farm.merge(camera.width, camera.height, 2, results), reference)


def test_naive_merge_is_not_exact():
    """Negative control: the same samples added one after another (the order of a plain running sum) differ from
    the tree's sum in the last bits, so the identity above is not a tautology of float addition."""
    scene, camera, settings = _setup()
    reference, _ = render(scene, camera, settings)
    prepared = prepare(scene, camera)
    naive = np.zeros_like(reference.sum)
    for s in range(settings.samples):
        naive = naive + render_samples(prepared, camera, settings, s, s + 1)[0][2].sum
    assert np.allclose(naive, reference.sum, rtol=1e-12)
    assert not np.array_equal(naive, reference.sum)


def test_tree_blocks_cover_in_order():
    assert tree_blocks(0, 16) == [(0, 16)]
    assert tree_blocks(5, 11) == [(5, 6), (6, 8), (8, 11)][:2] + [(8, 10), (10, 11)]
    assert tree_blocks(0, 12, largest=4) == [(0, 4), (4, 8), (8, 12)]


def test_out_of_order_block_is_refused():
    film = Film(2, 1)
    z = np.zeros((2, 3))
    with pytest.raises(ValueError):
        film.add_node(slice(None), 1, z, z, 2, None, np.zeros((2, 1, 3)), np.zeros((2, 1), np.int64))
        film.add_node(slice(None), 2, z, z, 4, None, np.zeros((2, 1, 3)), np.zeros((2, 1), np.int64))
