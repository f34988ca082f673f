"""Embree's single-ray queries from compiled code (engine_core/kernels/embree.py) against accel.Accel's, which go
through embreex's run(): the same library and scene, so the same hits bit for bit (prim, t, u, v on hits; prim -1
and t = t_max on misses) and the same occlusion, on grazing, clipped and inside-out rays."""
import numpy as np
import pytest

pytest.importorskip("numba")

from engine_core.accel import Accel                                  # noqa: E402
from engine_core.kernels import embree                               # noqa: E402
from engine_core.kernels.jit import loop                             # noqa: E402

from analytic_scenes import uv_sphere                                # noqa: E402

pytestmark = pytest.mark.skipif(not embree.AVAILABLE, reason="libembree4 not found beside embreex")


@loop
def _trace(scene, o, d, t_max, f32, u32, address, prim, t, u, v, blocked):
    for i in range(len(o)):
        ray_o = (o[i, 0], o[i, 1], o[i, 2])
        ray_d = (d[i, 0], d[i, 1], d[i, 2])
        prim[i], t[i], u[i], v[i] = embree.intersect(scene, f32, u32, address, ray_o, ray_d, t_max[i])
        blocked[i] = embree.occluded(scene, f32, u32, address, ray_o, ray_d, t_max[i])


def _rays(n, seed=3):
    rng = np.random.default_rng(seed)
    o = rng.uniform(-3, 3, (n, 3)).astype(np.float32)
    o[: n // 4] *= np.float32(0.1)                                    # inside the sphere
    target = rng.normal(size=(n, 3)) * 0.8
    d = target - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    t_max = np.where(rng.uniform(size=n) < 0.3, rng.uniform(0.1, 4.0, n), 3.0e38).astype(np.float32)
    return o, d.astype(np.float32), t_max


def test_single_ray_queries_equal_embreex():
    positions, triangles = uv_sphere(1.0, (0.0, 0.0, 0.0), 48, 24)
    accel = Accel(positions, triangles, origin=np.zeros(3))
    accel.finish()
    scene = embree.scene_handle(accel)
    assert scene
    o, d, t_max = _rays(20000)
    want = accel.intersect(o, d, t_max)
    want_blocked = accel.occluded(o, d, t_max)
    f32, u32, address = embree.scratch()
    n = len(o)
    prim, t, u, v = np.zeros(n, np.int64), np.zeros(n, np.float32), np.zeros(n, np.float32), np.zeros(n, np.float32)
    blocked = np.zeros(n, bool)
    _trace(scene, o, d, t_max, f32, u32, address, prim, t, u, v, blocked)
    hit = want.prim >= 0
    assert 0.2 < hit.mean() < 0.9 and 0.05 < (hit & (t_max < 1e30)).mean()
    np.testing.assert_array_equal(prim, want.prim)
    np.testing.assert_array_equal(t, want.t)
    np.testing.assert_array_equal(u[hit], want.u[hit])
    np.testing.assert_array_equal(v[hit], want.v[hit])
    np.testing.assert_array_equal(blocked, want_blocked)
    assert blocked.any() and not blocked.all()
