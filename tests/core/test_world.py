"""The world light: equirectangular mapping, importance sampling by luminance (chi-square), pdf, integrals."""
import numpy as np
import pytest

from chi2 import chi2_directions, chi2_quantile, sphere_integral
from engine_core.lights import world as W
from engine_core.sampling import rng


def _u(n, seed=0):
    keys = rng.path_keys(seed, np.arange(n), np.zeros(n, np.uint64))
    return rng.uniform2(keys, 0).astype(np.float64)


def _image(h=16, w=32):
    g = np.random.default_rng(3)
    img = g.gamma(0.7, size=(h, w, 3))
    img[3:5, 7:10] *= 40.0                       # a bright "sun" patch
    img[h - 2:, :] = 0.0                          # a black band near the bottom pole
    return img


def test_mapping_matches_blender_convention_and_round_trips():
    # +X is the image center, +Y a quarter to the left, +Z the top row
    u, v = W.direction_to_uv(np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [-1.0, 0, 0]]))
    assert np.allclose(u, [0.5, 0.25, 0.5, 0.0], atol=1e-12) and np.allclose(v, [0.5, 0.5, 1.0, 0.5])
    uu, vv = np.meshgrid(np.linspace(0.01, 0.99, 17), np.linspace(0.02, 0.98, 13))
    d = W.uv_to_direction(uu.ravel(), vv.ravel())
    u2, v2 = W.direction_to_uv(d)
    assert np.allclose(u2, uu.ravel(), atol=1e-12) and np.allclose(v2, vv.ravel(), atol=1e-12)


def test_texel_choice_chi_square():
    """Sampled texels follow P_pixel = lum x sin(theta) / sum (pooled below 5 expected)."""
    world = W.build_world([0, 0, 0], _image())
    n = 1_000_000
    wi, _, _ = W.sample(world, _u(n))
    h, w = world.pixel_p.shape
    u, v = W.direction_to_uv(wi)
    idx = np.minimum(((1 - v) * h).astype(int), h - 1) * w + np.minimum((u * w).astype(int), w - 1)
    observed = np.bincount(idx, minlength=h * w).astype(float)
    expected = n * world.pixel_p.ravel()
    assert observed[expected == 0].sum() == 0                 # never a black texel
    keep = expected >= 5
    stat = np.sum((observed[keep] - expected[keep]) ** 2 / expected[keep])
    assert stat < chi2_quantile(keep.sum() - 1), stat
    # negative control: the same counts against a density without the sin(theta) factor fail
    lum = (world.image @ W.LUMINANCE).ravel()
    wrong = n * lum / lum.sum()
    k2 = wrong >= 5
    assert np.sum((observed[k2] - wrong[k2]) ** 2 / wrong[k2]) > chi2_quantile(k2.sum() - 1)


def test_directions_chi_square_against_pdf():
    world = W.build_world([0, 0, 0], _image(8, 16))
    wi, _, _ = W.sample(world, _u(1_000_000, seed=1))
    stat, dof = chi2_directions(wi, lambda d: W.pdf(world, d), n_theta=24, n_phi=48)
    assert stat < chi2_quantile(dof), (stat, dof)


def test_pdf_normalised_consistent_and_estimates_the_integral():
    world = W.build_world([0, 0, 0], _image())
    assert abs(sphere_integral(lambda d: W.pdf(world, d), n_theta=96, n_phi=128) - 1.0) < 2e-3
    wi, L, p = W.sample(world, _u(400_000, seed=2))
    assert np.allclose(W.pdf(world, wi), p, rtol=1e-9)
    exact = np.array([sphere_integral(lambda d, c=c: W.eval_radiance(world, d)[:, c], n_theta=96, n_phi=128)
                      for c in range(3)])
    est = (L / p[:, None]).mean(axis=0)
    se = (L / p[:, None]).std(axis=0) / np.sqrt(len(p))
    assert np.all(np.abs(est - exact) < 4 * se + 1e-3 * exact), (est, exact)


def test_constant_world_sampling_and_degenerate_images():
    world = W.build_world([0.5, 1.0, 2.0])
    wi, L, p = W.sample(world, _u(1000))
    assert np.allclose(L, [0.5, 1.0, 2.0]) and np.allclose(p, 1 / (4 * np.pi))
    black = W.build_world([0, 0, 0], np.zeros((4, 8, 3)))
    assert black.black
    bad = np.full((4, 8, 3), np.nan)
    bad[1, 2] = (1.0, 1.0, 1.0)
    w2 = W.build_world([0, 0, 0], bad)
    wi, L, p = W.sample(w2, _u(1000))
    assert np.all(np.isfinite(L)) and np.all(np.isfinite(p)) and np.all(p > 0)


@pytest.mark.parametrize("u", [[0.0, 0.0], [1 - 2 ** -24, 1 - 2 ** -24], [0.5, 1 - 2 ** -24]])
def test_sampling_extremes_stay_finite(u):
    world = W.build_world([0, 0, 0], _image())
    wi, L, p = W.sample(world, np.array([u]))
    assert np.all(np.isfinite(wi)) and np.all(np.isfinite(L)) and np.all(np.isfinite(p))
