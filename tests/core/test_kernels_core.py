"""The compiled backend's own per-row pieces against their NumPy twins: the sampler bit for bit, hit geometry and
spawned origins to the last bit (the same float64 operations in the same order; the interpolated shading normal
to an ulp, since NumPy's einsum orders its sum of squares its own way)."""
import numpy as np
import pytest

pytest.importorskip("numba")

from engine_core import geometry
from engine_core.accel import Accel
from engine_core.kernels import camera as kcamera
from engine_core.kernels import geometry as kg
from engine_core.kernels import sampler as ks
from engine_core.kernels.jit import loop
from engine_core.records import Hits
from engine_core.sampling.sampler import DIM_LENS, Sampler

from analytic_scenes import uv_sphere


@loop
def _draw(pixel_key, index, path_key, stratified_dims, dim):
    n = len(pixel_key)
    u, u0, u1 = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        u[i] = ks.get1d(pixel_key[i], index[i], path_key[i], stratified_dims, dim)
        u0[i], u1[i] = ks.get2d(pixel_key[i], index[i], path_key[i], stratified_dims, dim)
    return u, u0, u1


@pytest.mark.parametrize("stratified, batches", [(True, 1), (True, 2), (False, 1)])
def test_sampler_matches_numpy_bit_for_bit(stratified, batches):
    sampler = Sampler(stratified=stratified, stratified_dims=23, batches=batches)
    rng = np.random.default_rng(3)
    keys = sampler.keys(12345, rng.integers(0, 1 << 22, 4000), rng.integers(0, 1 << 40, 4000))
    for dim in (0, 1, 2, 9, 21, 22, 23, 60, DIM_LENS, (1 << 20) + 7):
        u, u0, u1 = _draw(keys.pixel_key, keys.index, keys.path_key, sampler.stratified_dims, dim)
        ref1, ref2 = sampler.get1d(keys, dim), sampler.get2d(keys, dim)
        np.testing.assert_array_equal(u, ref1.astype(np.float64), err_msg=f"1d dim {dim}")
        np.testing.assert_array_equal(np.stack([u0, u1], 1), ref2.astype(np.float64), err_msg=f"2d dim {dim}")
        assert u.max() < 1.0 and u0.max() < 1.0


def test_sampler_control_differs():
    """The comparison above can fail: another dimension's values are not these."""
    sampler = Sampler(stratified_dims=23)
    keys = sampler.keys(1, np.arange(1000), np.zeros(1000))
    u, _, _ = _draw(keys.pixel_key, keys.index, keys.path_key, 23, 4)
    assert not np.array_equal(u, sampler.get1d(keys, 5).astype(np.float64))


@pytest.mark.parametrize("stratified", [True, False])
def test_bounce_samples_match_numpy_bit_for_bit(stratified):
    """A bounce's numbers for a whole wave (the SIMD loop, both draws made and one kept) are the NumPy sampler's at
    each path's own depth, across the stratified boundary (23: vertex 3 straddles it)."""
    from engine_core.integrators.path import (DIM_BOUNCE, DIMS_PER_BOUNCE, DIM_BSDF, DIM_LIGHT_POINT,
                                              DIM_LIGHT_SELECT, DIM_LOBE, DIM_RR)
    sampler = Sampler(stratified=stratified, stratified_dims=23)
    rng = np.random.default_rng(11)
    n = 3001                                       # not a multiple of any SIMD width: the loop's tail too
    keys = sampler.keys(99, rng.integers(0, 1 << 22, n), rng.integers(0, 1 << 40, n))
    depth = rng.integers(0, 9, n).astype(np.int64)
    out = np.full((ks.N_BOUNCE_SAMPLES, n + 5), -1.0)
    ks.bounce_samples(keys.pixel_key, keys.index, keys.path_key, depth, n, sampler.stratified_dims, DIM_BOUNCE,
                      DIMS_PER_BOUNCE, out)
    assert (out[:, n:] == -1.0).all()              # nothing written past the live paths
    for d in np.unique(depth):
        rows = np.flatnonzero(depth == d)
        k = keys.take(rows)
        dim = DIM_BOUNCE + DIMS_PER_BOUNCE * int(d)
        for row, offset in ((ks.U_LIGHT_SELECT, DIM_LIGHT_SELECT), (ks.U_LOBE, DIM_LOBE), (ks.U_RR, DIM_RR)):
            np.testing.assert_array_equal(out[row, rows], sampler.get1d(k, dim + offset).astype(np.float64),
                                          err_msg=f"depth {d} row {row}")
        for row, offset in ((ks.U_LIGHT_0, DIM_LIGHT_POINT), (ks.U_BSDF_0, DIM_BSDF)):
            np.testing.assert_array_equal(out[row:row + 2, rows].T, sampler.get2d(k, dim + offset).astype(np.float64),
                                          err_msg=f"depth {d} row {row}")


def test_sobol_dim1_in_shifts_is_the_byte_tables():
    """Sobol's second dimension as a superset sum over bit positions (five shifts) is the byte tables' XOR of
    generator columns, reversed, for every bit alone and random indices; a control with one mask wrong is not."""
    from engine_core.sampling.sobol import _V1_TABLES, reverse_bits

    @loop
    def reversed_points(index):
        out = np.empty(len(index), np.uint32)
        for i in range(len(index)):
            out[i] = ks._sobol_dim1_reversed32(index[i])
        return out

    rng = np.random.default_rng(5)
    index = np.concatenate([np.uint32(1) << np.arange(32, dtype=np.uint32), np.array([0, 0xFFFFFFFF], np.uint32),
                            rng.integers(0, 1 << 32, 100000, dtype=np.uint64).astype(np.uint32)])
    tables = (_V1_TABLES[0, index & 255] ^ _V1_TABLES[1, (index >> 8) & 255] ^ _V1_TABLES[2, (index >> 16) & 255]
              ^ _V1_TABLES[3, index >> 24])
    np.testing.assert_array_equal(reverse_bits(reversed_points(index)), tables)
    z = index.copy()
    for shift, mask in ((1, 0x55555555), (2, 0x33333333), (4, 0x0F0F0F0F), (8, 0x00FF0FFF), (16, 0x0000FFFF)):
        z ^= (z >> np.uint32(shift)) & np.uint32(mask)
    assert not np.array_equal(reverse_bits(z), tables)


@loop
def _surfaces(vertices, normals, corner, smooth, prim, b1, b2, wo, w):
    n = len(prim)
    p, err, ng, ns, o = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    front = np.empty(n, np.bool_)
    for i in range(n):
        wo_i = (wo[i, 0], wo[i, 1], wo[i, 2])
        a, b, c, d, f = kg.surface(vertices, normals, corner, smooth, prim[i], b1[i], b2[i], wo_i)
        for k in range(3):
            p[i, k], err[i, k], ng[i, k], ns[i, k] = a[k], b[k], c[k], d[k]
        front[i] = f
        q = kg.offset_origin(a, b, c, (w[i, 0], w[i, 1], w[i, 2]))
        o[i, 0], o[i, 1], o[i, 2] = q
    return p, err, ng, ns, front, o


@pytest.mark.parametrize("smooth", [False, True])
@pytest.mark.parametrize("scale", [1e-4, 1.0, 1e5])
def test_surface_interaction_matches_numpy(smooth, scale):
    v, t = uv_sphere(radius=scale, center=(0.3 * scale, -2 * scale, 5 * scale))
    accel = Accel(v, t, origin=np.zeros(3))
    accel.finish()
    rng = np.random.default_rng(7)
    n = 3000
    prim = rng.integers(0, len(accel.tri_idx), n)
    b = rng.random((n, 2)).astype(np.float32)
    b = np.where(b.sum(1, keepdims=True) > 1, 1 - b, b).astype(np.float32)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d = d.astype(np.float32)
    w = rng.normal(size=(n, 3))
    corner = None
    if smooth:
        corner = np.asarray(v[t][accel.tri_idx] - np.array([0.3, -2, 5]) * scale, np.float64)
        corner /= np.linalg.norm(corner, axis=2, keepdims=True)
    hits = Hits(t=np.ones(n, np.float32), prim=prim, u=b[:, 0], v=b[:, 1])
    si = geometry.surface_interaction(accel, hits, d, np.zeros(len(t), np.int64), corner)
    ref_o = geometry.offset_origin(si.p, si.p_error, si.ng, w)
    wo = -d.astype(np.float64)
    got = _surfaces(np.ascontiguousarray(accel.vertices, np.float32), np.ascontiguousarray(accel.normals, np.float64),
                    corner if smooth else np.zeros((1, 3, 3)), smooth, prim, b[:, 0], b[:, 1], wo, w)
    for name, a, ref in zip(("p", "p_error", "ng", "ns", "front", "origin"), got,
                            (si.p, si.p_error, si.ng, si.ns, si.front, ref_o)):
        if name == "ns":       # NumPy's einsum sums |n|^2 in its own order: the unit normal may differ by an ulp
            np.testing.assert_allclose(a, ref, rtol=0, atol=4e-16, err_msg=name)
        else:
            np.testing.assert_array_equal(a, np.asarray(ref, a.dtype), err_msg=name)


@loop
def _keys(seed, pixel, sample, batches):
    n = len(pixel)
    out = np.empty((n, 3), np.uint64)
    for i in range(n):
        a, b, c = kcamera.keys(seed, pixel[i], sample[i], batches)
        out[i, 0], out[i, 1], out[i, 2] = a, b, c
    return out


@pytest.mark.parametrize("batches", [1, 2, 3])
def test_sample_keys_match_numpy_bit_for_bit(batches):
    rng = np.random.default_rng(5)
    pixel = rng.integers(0, 1 << 24, 5000)
    sample = rng.integers(0, 1 << 40, 5000).astype(np.uint64)
    sample[:10] = np.arange(10)
    ref = Sampler(batches=batches).keys(4242, pixel, sample)
    got = _keys(4242, pixel, sample, batches)
    for k, name in enumerate(("pixel_key", "index", "path_key")):
        np.testing.assert_array_equal(got[:, k], getattr(ref, name).astype(np.uint64), err_msg=name)


@pytest.mark.parametrize("orthographic", [False, True])
def test_camera_rays_match_numpy(orthographic):
    """kernels/camera.fill against camera.generate_rays on the same film jitter: float32 rays equal but for a last
    bit (NumPy's einsum orders its sums its own way), extents the same."""
    from analytic_scenes import look_at_camera
    from engine_core.camera import camera_sample, generate_rays
    from engine_core.kernels import path as kpath
    camera = look_at_camera(eye=(1.0, -3.0, 2.0), target=(0, 0, 0.5), size=(40, 30))
    camera.orthographic, camera.clip_start, camera.clip_end = orthographic, 0.1, 50.0
    n = 1200
    pixel = np.arange(n) % (40 * 30)
    sample = (np.arange(n) // (40 * 30)).astype(np.uint64)
    sampler = Sampler(stratified_dims=23)
    origin = np.array([0.5, -1.0, 0.25])
    o, d, t_max = generate_rays(camera, pixel, camera_sample(sampler, sampler.keys(7, pixel, sample), camera), origin)
    slots = kpath._paths(n)
    L = np.zeros((n, 3))
    written = kcamera.fill(kcamera.camera_tuple(camera, origin), 7, 1, 23, pixel, sample, 0, n, slots, 0, L)
    assert written == n
    np.testing.assert_allclose(slots.o, o, rtol=2e-7, atol=2e-7)
    np.testing.assert_allclose(slots.d, d, rtol=2e-7, atol=2e-7)
    np.testing.assert_allclose(slots.t_max, t_max, rtol=2e-7)
    assert np.mean(np.all(slots.d == d, axis=1)) > 0.9
