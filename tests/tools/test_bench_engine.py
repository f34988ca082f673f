"""The engine benchmark's pure parts (tools/bench/engine.py, engine_memory.py): ray recording and replay, profile
grouping, memory arithmetic. No bpy: a fake accelerator and a two-triangle embreex scene."""
import io
import sys
import types

import numpy as np
import pytest

from bench import engine as be
from bench import engine_memory as bm


def _quad():
    """Two triangles covering z = 1 over x, y in [0, 1]."""
    return np.array([[[0, 0, 1], [1, 0, 1], [0, 1, 1]], [[1, 0, 1], [1, 1, 1], [0, 1, 1]]], np.float32)


class _FakeHits:
    def __init__(self, prim):
        self.prim = prim


class _FakeAccel:
    def __init__(self):
        self.calls = 0

    def intersect(self, o, d, t_max=None):
        self.calls += 1
        return _FakeHits(np.where(d[:, 2] > 0, 0, -1))

    def occluded(self, o, d, t_max):
        self.calls += 1
        return d[:, 2] > 0


def test_t_far_matches_the_engine_convention():
    assert np.all(be.t_far(3, None) == np.float32(3.0e38))
    far = be.t_far(2, np.array([1.5, np.inf]))
    assert far.dtype == np.float32 and far[0] == 1.5 and far[1] == np.float32(3.0e38)
    assert np.all(be.t_far(4, 2.0) == 2.0)


def test_harmless_rays_replaces_non_finite_rows_on_copies():
    o = np.array([[0, 0, 0], [np.nan, 0, 0]], np.float64)
    d = np.array([[0, 0, 1], [0, 0, 1]], np.float64)
    o32, d32, ok = be.harmless_rays(o, d)
    assert o32.dtype == np.float32 and o32.flags.c_contiguous
    assert list(ok) == [True, False] and np.all(o32[1] == 0) and np.isnan(o[1, 0])


def test_recorder_keeps_rays_and_answers_and_restores_the_class():
    accel = _FakeAccel()
    o = np.zeros((3, 3), np.float32)
    d = np.array([[0, 0, 1], [0, 0, -1], [0.1, 0.1, 1]], np.float32)
    orig = _FakeAccel.intersect
    with be.RayRecorder(_FakeAccel) as rec:
        hits = accel.intersect(o, d)
        blocked = accel.occluded(o, d, np.full(3, 5.0, np.float32))
        d[0] = (1, 0, 0)                                   # the engine reusing its arrays must not alter the record
    assert _FakeAccel.intersect is orig and accel.calls == 2
    assert list(hits.prim) == [0, -1, 0] and list(blocked) == [True, False, True]
    assert rec.rays == 6 and rec.accels == [accel]
    kind, o_rec, d_rec, far, answer = rec.batches[0]
    assert kind == "INTERSECT" and np.all(far == np.float32(3.0e38)) and list(d_rec[0]) == [0, 0, 1]
    assert rec.batches[1][0] == "OCCLUDED" and np.all(rec.batches[1][3] == 5.0)


def test_replay_through_raw_embree_agrees_with_the_recorded_answers():
    scene = be.raw_scene(_quad())
    o = np.array([[0.25, 0.25, 0], [0.75, 0.8, 0], [2, 2, 0], [0.2, 0.3, 0]], np.float32)
    d = np.tile(np.array([[0, 0, 1]], np.float32), (4, 1))
    batches = [("INTERSECT", o, d, be.t_far(4, None), np.array([0, 1, -1, -1])),
               ("OCCLUDED", o, d, be.t_far(4, np.array([2, 2, 2, 0.5])), np.array([True, True, False, False]))]
    for threads in (1, 2):
        wall, busy, agree = be.replay(scene, batches, threads)
        assert wall > 0 and busy > 0
        assert agree == pytest.approx(7 / 8)              # ray 3's recorded prim (-1) is wrong on purpose
    assert np.all(batches[0][3] == np.float32(3.0e38))    # the recorded extents are not overwritten


def test_module_of_names_repo_files_packages_and_c_functions(tmp_path):
    repo = tmp_path
    (repo / "engine_core").mkdir()
    f = repo / "engine_core" / "path.py"
    f.write_text("")
    assert be.module_of(str(f), "radiance", repo) == "engine_core/path.py"
    site = str(repo / ".venv/lib/python3.11/site-packages/numpy/core/shape_base.py")
    assert be.module_of(site, "stack", repo) == "numpy"
    assert be.module_of("~", "<method 'reduce' of 'numpy.ufunc' objects>", repo) == "numpy (C)"
    assert be.module_of("~", "<built-in method numpy.core._multiarray_umath.c_einsum>", repo) == "numpy (C)"
    assert be.module_of("~", "<built-in method builtins.len>", repo) == "builtins (C)"
    assert be.module_of("~", "<method 'append' of 'list' objects>", repo) == "builtins (C)"
    assert be.module_of("/usr/lib/python3.11/threading.py", "wait", repo) == "stdlib"


def test_group_self_time_and_top_functions(tmp_path):
    a = str(tmp_path / "a.py")
    stats = {(a, 1, "f"): (1, 2, 0.5, 1.0, {}), (a, 9, "g"): (1, 1, 0.25, 0.25, {}),
             ("~", 0, "<method 'sum' of 'numpy.ndarray' objects>"): (4, 4, 1.0, 1.0, {})}
    groups = be.group_self_time(stats, tmp_path)
    assert groups == [("numpy (C)", 1.0, 4), ("a.py", 0.75, 3)]
    top = be.top_functions(stats, n=2, repo=tmp_path)
    assert [t[1] for t in top] == [1.0, 0.5] and top[1][0] == "a.py:1 f"
    assert be.top_functions(stats, n=1, key=3, repo=tmp_path)[0][2] == 1.0


def test_memory_per_path_counts_the_waves_in_flight():
    beyond, flight, executing = bm.memory_per_path(1100, 60, 40, paths_total=10 ** 6, threads=2, wave_size=250)
    assert beyond == 1000 and flight == 1.0 and executing == 2.0
    _, flight, executing = bm.memory_per_path(1100, 60, 40, paths_total=100, threads=2, wave_size=250)
    assert flight == executing == 10.0                     # a render smaller than one wave


def test_parse_size():
    assert bm.parse_size("512") == (512, 512)
    assert bm.parse_size("4K") == (3840, 2160)
    assert bm.parse_size("320x240") == (320, 240)


def test_unpickler_maps_the_addon_package_to_the_plain_core(monkeypatch):
    """Scenes exported under kajiya.engine_core load as engine_core in a worker without bpy."""
    plain = types.ModuleType("engine_core_fake")
    plain.Thing = type("Thing", (), {})
    monkeypatch.setitem(sys.modules, plain.__name__, plain)
    unpickler = bm._CoreUnpickler(io.BytesIO(b""))
    assert unpickler.find_class(be.PKG + ".engine_core_fake", "Thing") is plain.Thing
    assert unpickler.find_class("engine_core_fake", "Thing") is plain.Thing


def test_md_table():
    assert be.md_table(("a", "b"), [(1, 2)]) == "| a | b |\n|---|---|\n| 1 | 2 |\n"
