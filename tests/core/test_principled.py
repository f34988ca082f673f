"""The combined material BSDF (bsdfs/principled.py): lobe mixing, its pdf, furnaces of delta lobes, pruning."""
import numpy as np
import pytest

from chi2 import chi2_directions, chi2_quantile, sphere_integral
from engine_core import DebugSwitches, Materials, RenderSettings, Scene, render
from engine_core.bsdfs import principled
from engine_core.sampling import rng

from analytic_scenes import furnace_scene, look_at_camera, mixed_material

pytestmark = pytest.mark.usefixtures("backend")   # every render here on both backends (conftest.py)

FURNACE_CAMERA = dict(eye=(0, -4, 0), target=(0, 0, 0), half_width=0.3, size=(24, 24))


def _material(**kw):
    return mixed_material(**kw)


def _record(mat, n, wo, front=True):
    row = np.zeros(n, np.int64)
    ns = np.tile([0.0, 0.0, 1.0], (n, 1))
    wo = np.tile(np.asarray(wo, np.float64) / np.linalg.norm(wo), (n, 1))
    return principled.prepare(mat, row, ns, wo, np.full(n, front), principled.active_lobes(mat))


def _u(n, seed):
    keys = rng.path_keys(seed, np.arange(n), np.zeros(n, np.uint64))
    return rng.uniform(keys, 0), rng.uniform2(keys, 1)


@pytest.mark.parametrize("wo", [(0, 0, 1), (0.6, 0, 0.8), (0.99, 0, 0.141)])
def test_mixed_lobes_chi_square_and_consistency(wo):
    n = 1_000_000
    rec = _record(_material(), n, wo)
    u_lobe, u = _u(n, 3)
    wi, weight, pdf, delta = principled.sample(rec, u_lobe, u)
    assert not delta.any()
    kept = pdf > 0

    def pdf_fn(w):
        r = _record(_material(), len(w), wo)
        return principled.evaluate(r, w)[1]

    stat, dof = chi2_directions(wi[kept], pdf_fn, n_theta=24, n_phi=48, normalise=True)
    assert stat < chi2_quantile(dof), (stat, dof)
    f, pdf_eval = principled.evaluate(_record(_material(), 2000, wo), wi[:2000])
    ok = pdf[:2000] > 0                                   # lost samples (weight 0) report pdf 0
    assert ok.mean() > 0.9
    assert np.allclose(pdf_eval[ok], pdf[:2000][ok], rtol=1e-6, atol=1e-12)
    cos = np.abs(wi[:2000, 2])
    assert np.allclose(weight[:2000][ok], (f[ok] * cos[ok, None]) / pdf[:2000][ok, None], rtol=1e-6)
    total = sphere_integral(lambda w: principled.evaluate(_record(_material(), len(w), wo), w)[1],
                            n_theta=96, n_phi=96)
    assert total <= 1.0 + 2e-3 and total > 0.8, total


def test_chi_square_rejects_a_wrong_lobe_mix():
    # negative control: samples from the real mixture against the pdf of a mixture with a wrong metal roughness
    n, wo = 1_000_000, (0.6, 0, 0.8)
    wi, _, pdf, _ = principled.sample(_record(_material(), n, wo), *_u(n, 4))
    wrong = _material(metal_alpha=[0.15])
    stat, dof = chi2_directions(wi[pdf > 0], lambda w: principled.evaluate(_record(wrong, len(w), wo), w)[1],
                                n_theta=24, n_phi=48, normalise=True)
    assert stat > chi2_quantile(dof)


def test_energy_at_most_one():
    """White furnace of the material by importance sampling: E[weight] <= 1 per channel at any angle."""
    # a Principled-like split of unit energy: metallic 0.3, transmission 0.4 -> base 0.42, glass 0.28, metal 0.3
    white = _material(albedo=[[0.42] * 3], specular_tint=[[0.42] * 3], metal_f0=[[0.3] * 3], metal_f90=[[0.3] * 3],
                      glass_tint=[[0.28] * 3])
    for cos in (1.0, 0.5, 0.1, 1e-3):
        wo = (np.sqrt(1 - cos * cos), 0.0, cos)
        n = 200_000
        _, weight, _, _ = principled.sample(_record(white, n, wo), *_u(n, 5))
        assert np.all(weight.mean(axis=0) <= 1.0 + 4 * weight.std(axis=0) / np.sqrt(n)), (cos, weight.mean(axis=0))


def _sphere_furnace(materials, smooth=True, prune=True, **settings):
    base = furnace_scene()
    corners = base.positions[base.triangles]
    normals = corners / np.linalg.norm(corners, axis=2, keepdims=True) if smooth else None
    scene = Scene(base.positions, base.triangles, base.material_idx, materials, world_radiance=[1, 1, 1],
                  normals=normals)
    camera = look_at_camera(**FURNACE_CAMERA)
    film, _ = render(scene, camera, RenderSettings(debug=DebugSwitches(prune=prune), **settings))
    return film


@pytest.mark.parametrize("kind", ["mirror", "glass"])
def test_lossless_delta_furnace_is_exact(kind):
    """A perfect mirror (F = 1) or clear glass sphere under a uniform world of 1: every pixel is 1 (1e-5) on the
    faceted sphere. Smooth-shaded, a direction that the shading normal sends to the wrong side of a facet ends
    the path, as in Cycles (pdf 0 there): the mirror keeps every pixel at 1 thanks to the bent reflection normal,
    the glass loses a little at the silhouette."""
    zero = dict(albedo=[[0, 0, 0]], emission=[[0, 0, 0]])
    mat = (Materials(**zero, metal_f0=[[1, 1, 1]], metal_f90=[[1, 1, 1]], metal_alpha=[0.0]) if kind == "mirror"
           else Materials(**zero, glass_tint=[[1, 1, 1]], glass_alpha=[0.0], glass_eta=[1.5]))
    # facets near the poles trap rays by total internal reflection for more than 64 bounces: allow 512
    flat = _sphere_furnace(mat, smooth=False, samples=4, max_bounces=512, rr_depth=1 << 30, use_nee=False)
    assert np.abs(flat.mean() - 1.0).max() < 1e-5, np.abs(flat.mean() - 1.0).max()
    smooth = _sphere_furnace(mat, smooth=True, samples=4, max_bounces=64, rr_depth=1 << 30, use_nee=False)
    assert smooth.mean().mean() > 0.998 and smooth.mean().max() <= 1.0 + 1e-9
    if kind == "mirror":
        assert np.abs(smooth.mean() - 1.0).max() < 1e-5


def test_absorbing_glass_furnace_is_darker():
    # negative control for the exactness above: a tinted glass loses energy
    zero = dict(albedo=[[0, 0, 0]], emission=[[0, 0, 0]])
    film = _sphere_furnace(Materials(**zero, glass_tint=[[0.9, 0.9, 0.9]], glass_alpha=[0.0], glass_eta=[1.5]),
                           smooth=False, samples=4, max_bounces=64, rr_depth=1 << 30, use_nee=False)
    assert film.mean().min() < 0.95


def test_pruned_lobes_keep_the_image_bit_for_bit():
    """A diffuse-only scene renders the same bits with every lobe stage run (prune=False) as with pruning."""
    mat = Materials(albedo=[[0.7, 0.6, 0.5]], emission=[[0, 0, 0]])
    a = _sphere_furnace(mat, samples=4, prune=True)
    b = _sphere_furnace(mat, samples=4, prune=False)
    assert np.array_equal(a.sum, b.sum)
