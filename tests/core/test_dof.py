"""Depth of field (Cycles' thin lens, engine_core/camera.py): the aperture sampler is uniform on its disk or polygon
(chi-square), points on the plane in focus are sharp and others spread by exactly R (1 - z/f) times the lens point
(geometry), and a camera without depth of field draws no lens dimension, so its image keeps its bits."""
import dataclasses

import numpy as np
import pytest

from chi2 import chi2_cells, chi2_quantile
from engine_core import Camera, RenderSettings, render
from engine_core import camera as camera_module
from engine_core.camera import aperture_area, camera_sample, film_jitter, generate_rays, sample_aperture
from engine_core.integrators import path
from engine_core.sampling import rng, sobol
from engine_core.sampling.sampler import DIM_LENS, Sampler

from analytic_scenes import closed_box_scene, look_at_camera

pytestmark = pytest.mark.usefixtures("backend")   # every render here on both backends (conftest.py)

APERTURES = [(0, 0.0, 1.0), (0, 0.0, 1.6), (3, 0.2, 1.0), (5, 0.4, 1.0), (6, 0.0, 1.0), (5, -1.0, 0.7)]


def _u(n, seed=0):
    """n independent uniform pairs (the hash, float32 like the sampler's)."""
    keys = rng.path_keys(seed, np.arange(n), np.zeros(n, np.uint64))
    return rng.uniform2(keys, 0)


def _inside(q, blades, rotation, ratio):
    """The unit aperture as a set, written independently of the sampler: the disk, or the n-gon of circumradius 1
    whose edge normals point at rotation + 2 pi k / n (vertices at rotation + (2k + 1) pi / n), x / ratio."""
    x, y = q[..., 0] * ratio, q[..., 1]
    if blades < 3:
        return x * x + y * y <= 1.0
    inside = np.ones(x.shape, bool)
    for k in range(blades):
        phi = rotation + 2.0 * np.pi * k / blades
        inside &= x * np.cos(phi) + y * np.sin(phi) <= np.cos(np.pi / blades)
    return inside


def _chi2_on_shape(p, blades, rotation, ratio, n_cells=41, n_sub=24):
    """Pearson chi-square of points p (N, 2) against the uniform density on the shape: cells of the bounding box,
    each cell's expected share its area inside the shape (midpoint rule on n_sub^2 sub-cells). (stat, dof, area)."""
    half_x = 1.0 / ratio
    ex = np.linspace(-half_x, half_x, n_cells + 1)
    ey = np.linspace(-1.0, 1.0, n_cells + 1)
    sub = (np.arange(n_sub) + 0.5) / n_sub
    sx = (ex[:-1, None] + np.diff(ex)[:, None] * sub[None, :]).ravel()         # (n_cells * n_sub,)
    sy = (ey[:-1, None] + np.diff(ey)[:, None] * sub[None, :]).ravel()
    grid = np.stack(np.meshgrid(sx, sy, indexing="ij"), axis=-1)
    inside = _inside(grid, blades, rotation, ratio).reshape(n_cells, n_sub, n_cells, n_sub).sum(axis=(1, 3))
    cell_area = (2.0 * half_x / n_cells) * (2.0 / n_cells)
    share = inside / inside.sum()
    ix = np.clip(((p[:, 0] + half_x) / (2.0 * half_x) * n_cells).astype(int), 0, n_cells - 1)
    iy = np.clip(((p[:, 1] + 1.0) / 2.0 * n_cells).astype(int), 0, n_cells - 1)
    observed = np.bincount(ix * n_cells + iy, minlength=n_cells * n_cells)
    stat, dof = chi2_cells(observed, len(p) * share.ravel())
    return stat, dof, inside.sum() * cell_area / n_sub ** 2


@pytest.mark.parametrize("blades, rotation, ratio", APERTURES)
def test_aperture_sampling_is_uniform_on_its_shape(blades, rotation, ratio):
    p = sample_aperture(_u(1_000_000), blades, rotation, ratio)
    assert np.all(_inside(p * (1.0 - 1e-9), blades, rotation, ratio))       # every point on the aperture
    stat, dof, area = _chi2_on_shape(p, blades, rotation, ratio)
    assert stat < chi2_quantile(dof), (stat, dof)
    assert abs(area / aperture_area(blades, ratio) - 1.0) < 2e-3, (area, aperture_area(blades, ratio))


def test_chi_square_rejects_a_wrong_aperture_density_or_orientation():
    """Negative controls: triangles of the fan filled without the square root (too dense at the centre), and the
    right samples judged against the pentagon turned by half a side (Cycles' rotation convention matters)."""
    u = _u(1_000_000)
    scaled = u[:, 0].astype(np.float64) * 5
    k = np.floor(scaled)
    s = scaled - k                                                            # no sqrt: not uniform
    a0, a1 = 0.4 + (2 * k + 1) * np.pi / 5, 0.4 + (2 * k + 3) * np.pi / 5
    t = u[:, 1]
    bad = s[:, None] * np.stack([(1 - t) * np.cos(a0) + t * np.cos(a1), (1 - t) * np.sin(a0) + t * np.sin(a1)], -1)
    stat, dof, _ = _chi2_on_shape(bad, 5, 0.4, 1.0)
    assert stat > chi2_quantile(dof), (stat, dof)
    good = sample_aperture(u, 5, 0.4)
    assert not np.all(_inside(good, 5, 0.4 + np.pi / 5, 1.0))


def test_aperture_sampling_at_the_unit_square_extremes():
    edge = np.float32(1.0) - np.float32(2.0 ** -24)
    u = np.array([[0, 0], [0, edge], [edge, 0], [edge, edge], [0.5, 0.5], [2.0 ** -24, 2.0 ** -24]], np.float32)
    for blades, rotation, ratio in APERTURES:
        p = sample_aperture(u, blades, rotation, ratio)
        assert np.all(np.isfinite(p)) and np.all(_inside(p * (1.0 - 1e-7), blades, rotation, ratio))
    # a pentagon's corner is reached from both triangles that share it, on the unit circle
    corners = sample_aperture(np.array([[0.2 - 1e-9, 1.0 - 1e-9], [0.4 - 1e-9, 0.0]]), 5, 0.4)
    assert np.allclose(np.hypot(corners[:, 0], corners[:, 1]), 1.0, atol=1e-6)
    assert np.allclose(np.arctan2(corners[:, 1], corners[:, 0]), 0.4 + 3 * np.pi / 5, atol=1e-6)


def _random_camera(orthographic, clip_start=0.0, **dof):
    q, _ = np.linalg.qr(np.random.default_rng(7).normal(size=(3, 3)))
    m = np.eye(4)
    m[:3, :3] = q * np.sign(np.linalg.det(q))                                 # a rotation
    m[:3, 3] = (120.0, -45.0, 30.0)
    frame = (-0.6, 0.5, -0.3, 0.4) if not orthographic else (-2.0, 1.5, -1.0, 1.2)
    return Camera(world_from_camera=m, frame=frame, width=16, height=12, clip_start=clip_start,
                  orthographic=orthographic, **dof)


def _crossing(o, d, m, origin, depth):
    """World points (rebased) where rays o + t d meet the camera-space plane z = -depth; float64."""
    o, d = o.astype(np.float64), d.astype(np.float64)
    axis = m[:3, 2]
    z_o = (o - (m[:3, 3] - origin)) @ axis
    t = (-depth - z_o) / (d @ axis)
    return o + d * t[:, None]


@pytest.mark.parametrize("orthographic", [False, True])
def test_points_in_focus_are_sharp_and_others_spread_by_the_lens(orthographic):
    """Every lens point's ray through one film position meets the pinhole ray on the plane in focus z = -f; on the
    plane z = -z it is displaced by exactly (1 - z/f) times the lens point (camera x, y, m): blur R |1 - z/f|."""
    f, radius = 3.7, 0.3
    cam = _random_camera(orthographic, aperture_radius=radius, focus_distance=f, aperture_blades=5,
                         aperture_rotation=0.3, aperture_ratio=1.4)
    m = np.asarray(cam.world_from_camera)
    origin = m[:3, 3] + (0.25, -0.5, 0.125)                # the accelerator's rebased frame, near the camera
    n_film, n_lens = 40, 64
    pixel = np.repeat(np.arange(n_film) * 4 % (cam.width * cam.height), n_lens)
    u_film = np.repeat(_u(n_film, seed=1), n_lens, axis=0)
    u_lens = _u(n_film * n_lens, seed=2)
    o, d, t_max = generate_rays(cam, pixel, np.concatenate([u_film, u_lens], 1), origin)
    o0, d0, _ = generate_rays(dataclasses.replace(cam, aperture_radius=0.0), pixel, u_film, origin)
    assert o.dtype == d.dtype == t_max.dtype == np.float32 and np.all(np.isfinite(o)) and np.all(t_max > 0)
    assert np.allclose(np.linalg.norm(d.astype(np.float64), axis=1), 1.0, atol=1e-6)
    lens_world = (radius * sample_aperture(u_lens, 5, 0.3, 1.4)) @ m[:3, :2].T
    # clip_start = 0: rays start on the lens, the camera's x, y plane
    assert np.allclose(o - (o0 if orthographic else (m[:3, 3] - origin)), lens_world, atol=1e-5)
    for depth in (f, 0.9, 11.0):
        spread = _crossing(o, d, m, origin, depth) - _crossing(o0, d0, m, origin, depth)
        assert np.allclose(spread, lens_world * (1.0 - depth / f), atol=2e-5 * max(1.0, depth)), depth
    # a near clip plane moves the start along the ray (Cycles: by clip_start / cos of the pinhole ray for a
    # perspective camera; onto the plane z = -clip_start for an orthographic one), the ray itself unchanged
    clipped = dataclasses.replace(cam, clip_start=0.2)
    o_c, d_c, _ = generate_rays(clipped, pixel, np.concatenate([u_film, u_lens], 1), origin)
    assert np.array_equal(d_c, d)
    step = (o_c - o).astype(np.float64)
    assert np.allclose(np.cross(step, d.astype(np.float64)), 0.0, atol=1e-5)
    if orthographic:
        assert np.allclose(step @ m[:3, 2], -0.2, atol=1e-5)


def test_extreme_lens_settings_give_finite_rays():
    for dof in (dict(aperture_radius=2500.0, focus_distance=0.0), dict(aperture_radius=1e-9, focus_distance=1e6),
                dict(aperture_radius=0.1, focus_distance=2.0, aperture_ratio=0.01, aperture_blades=16)):
        for ortho in (False, True):
            cam = _random_camera(ortho, clip_start=0.1, **dof)
            u = np.concatenate([_u(500, 3), _u(500, 4)], axis=1)
            o, d, t_max = generate_rays(cam, np.arange(500) % 192, u, cam.position)
            assert np.all(np.isfinite(o)) and np.all(np.isfinite(d)) and np.all(t_max > 0), dof


class _Recording(Sampler):
    """A sampler that records which dimensions were drawn."""

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self.dims = set()

    def get1d(self, keys, dim):
        self.dims.add(dim)
        return super().get1d(keys, dim)

    def get2d(self, keys, dim):
        self.dims.add(dim)
        return super().get2d(keys, dim)


def test_a_pinhole_camera_draws_only_the_film_dimensions():
    scene, cam = _scene()
    sampler = _Recording(stratified_dims=path.STRATIFIED_DIMS)
    keys = sampler.keys(0, np.arange(64), np.zeros(64, np.uint64))
    assert np.array_equal(camera_sample(sampler, keys, cam), film_jitter(sampler, keys)) and sampler.dims == {0}
    sampler.dims.clear()
    u = camera_sample(sampler, keys, dataclasses.replace(cam, aperture_radius=0.1))
    assert u.shape == (64, 4) and sampler.dims == {0, DIM_LENS}


def test_the_lens_slot_moves_no_other_dimension():
    """DIM_LENS, DIM_LENS + 1 are no path vertex's dimension (Blender's max of 1024 bounces, Cycles' meaning: up to
    1025 reflections and the vertex past them) and no split light sample's (up to 64 per vertex)."""
    lens = {DIM_LENS, DIM_LENS + 1}
    vertex = {path.DIM_BOUNCE + path.DIMS_PER_BOUNCE * depth + off for depth in range(1027)
              for off in range(path.DIMS_PER_BOUNCE)}
    assert not lens & vertex and not lens & {0, 1}
    dims = np.array(sorted(vertex))
    j = np.arange(1, 64)
    split = path.DIM_SPLIT_BASE + path.DIMS_PER_BOUNCE * (dims[:, None] * 64 + j[None, :])
    assert split.min() > DIM_LENS + 1


def test_the_lens_is_stratified_per_pixel():
    """With the stratified sampler, 16 samples of a pixel put one lens sample in each of 4 x 4 cells (the Sobol
    pair of DIM_LENS); the independent sampler hashes it."""
    s = Sampler(stratified=True, stratified_dims=path.STRATIFIED_DIMS)
    keys = s.keys(5, np.full(16, 321), np.arange(16, dtype=np.uint64))
    u = s.get2d(keys, DIM_LENS)
    assert np.array_equal(u, sobol.sample_2d(keys.pixel_key, keys.index, DIM_LENS))
    assert len(np.unique((u[:, 0] * 4).astype(int) * 4 + (u[:, 1] * 4).astype(int))) == 16
    independent = Sampler(stratified=False)
    keys = independent.keys(5, np.full(16, 321), np.arange(16, dtype=np.uint64))
    assert np.array_equal(independent.get2d(keys, DIM_LENS), rng.uniform2(keys.path_key, DIM_LENS))


def _scene():
    return closed_box_scene(0.7, 0.3), look_at_camera(eye=(0.2, -0.3, 0.1), target=(0, 1, 0), half_width=0.9,
                                                      size=(24, 20))


def test_pinhole_image_never_reaches_the_lens_code(monkeypatch):
    """No depth of field: the thin-lens code is not run, so the image is the pinhole image of before, bit for bit
    (measured against the code before depth of field: perspective and orthographic, stratified and independent)."""
    scene, cam = _scene()
    before, _ = render(scene, cam, RenderSettings(samples=4, seed=3))

    def boom(*args, **kw):
        raise AssertionError("a pinhole camera reached the thin-lens code")
    monkeypatch.setattr(camera_module, "sample_aperture", boom)
    monkeypatch.setattr(camera_module, "_thin_lens_rays", boom)
    after, _ = render(scene, dataclasses.replace(cam, aperture_radius=0.0, focus_distance=2.0, aperture_blades=5),
                      RenderSettings(samples=4, seed=3))
    assert np.array_equal(before.sum, after.sum)
    with pytest.raises(AssertionError):
        render(scene, dataclasses.replace(cam, aperture_radius=0.05), RenderSettings(samples=1, seed=3))


def test_depth_of_field_image_is_deterministic_and_wave_independent():
    scene, cam = _scene()
    cam = dataclasses.replace(cam, aperture_radius=0.08, focus_distance=1.0, aperture_blades=6)
    a, _ = render(scene, cam, RenderSettings(samples=2, seed=2, wave_size=97, threads=1))
    b, _ = render(scene, cam, RenderSettings(samples=2, seed=2, wave_size=1 << 14, threads=2))
    assert np.allclose(a.sum, b.sum, rtol=1e-12, atol=1e-15)
    pinhole, _ = render(scene, dataclasses.replace(cam, aperture_radius=0.0), RenderSettings(samples=2, seed=2))
    assert not np.allclose(a.sum, pinhole.sum)                          # the lens is in use
