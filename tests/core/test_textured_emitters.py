"""Textured emitters under next-event estimation (lights/mesh_emitters.py TexturedCells): points drawn by the
program's luminance over the warp's equal-area cells (chi-square, against the tabulated pdf), the area pdf's
normalisation, the two strategies' agreement on a floor lit by a 100:1 checker, and a closed form (a receiver under
a linear-gradient square: the odd part of the radiance integrates to 0, so E = L(centre) x the square's integral).
"""
import numpy as np
import pytest

from chi2 import chi2_cells, chi2_quantile, z_quantile
from engine_core import DebugSwitches, Materials, RenderSettings, Scene, render
from engine_core.accel import Accel
from engine_core.lights import mesh_emitters, selection
from engine_core.lights import world as world_light
from engine_core.lights.light_set import LightSet
from engine_core.nodes import apply, compile_program, const
from engine_core.nodes.expr import add, mul
from engine_core.sampling import rng

from analytic_scenes import look_at_camera

BRIGHT, DARK = 10.0, 0.1               # the checker's radiances: a 100:1 range
RHO = 0.8                              # the floor's albedo


def _checker_program(scale=4.0):
    """Le = BRIGHT or DARK by Cycles' Checker Texture of the world position (squares of 1 / scale m)."""
    position = apply("input.position", width=3)
    emission = apply("tex.checker", position, const(BRIGHT, 3), const(DARK, 3), np.float64(scale), width=3,
                     output="color")
    return compile_program({"emission": emission})


def _gradient_program(half, lo=DARK, hi=BRIGHT):
    """Le = lo + (hi - lo) (x + half) / (2 half): linear in x over the square [-half, half]^2 (100:1)."""
    position = apply("input.position", width=3)
    vector = add(mul(position, const(0.5 / half, 1)), const([0.5, 0.5, 0.5], 3))
    fac = apply("tex.gradient", vector, gradient_type="LINEAR")
    return compile_program({"emission": add(mul(fac, const([hi - lo] * 3, 3)), const([lo] * 3, 3))})


def _quad(half, z, facing_down=True):
    v = np.array([[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]], np.float64)
    t = np.array([[0, 2, 1], [0, 3, 2]]) if facing_down else np.array([[0, 1, 2], [0, 2, 3]])
    return v, t


def _scene(program, light_half=0.5, height=1.5, floor_half=2.0, constant_light=False):
    """A Lambertian floor (z = 0) under a textured emissive square facing down (material 1); black world.
    constant_light: also a small constant emitter (material 2), to mix both kinds in one table."""
    vf, tf = _quad(floor_half, 0.0, facing_down=False)
    vl, tl = _quad(light_half, height)
    parts_v, parts_t, mats = [vf, vl], [tf, tl + 4], [0, 0, 1, 1]
    if constant_light:
        vc, tc = _quad(0.1, height, facing_down=True)
        parts_v.append(vc + [1.2, 0.0, 0.0])
        parts_t.append(tc + 8)
        mats += [2, 2]
    albedo = [[RHO] * 3, [0.0] * 3, [0.0] * 3]
    emission = [[0.0] * 3, [0.0] * 3, [3.0] * 3]
    materials = Materials(albedo=albedo, emission=emission, programs=[None, program, None])
    return Scene(np.concatenate(parts_v), np.concatenate(parts_t), np.array(mats), materials,
                 world_radiance=[0.0] * 3)


def _table(scene):
    accel = Accel(scene.positions, scene.triangles, origin=np.zeros(3))
    table = mesh_emitters.build(accel, scene.material_idx, scene.materials.emission, scene)
    accel.finish()
    return accel, table


def _u(n, seed=0):
    keys = rng.path_keys(seed, np.arange(n), np.zeros(n, np.uint64))
    return rng.uniform(keys, 0), rng.uniform2(keys, 1)


def _barycentrics(accel, prim, y):
    v = accel.vertices[prim].astype(np.float64)
    e1, e2, d = v[:, 1] - v[:, 0], v[:, 2] - v[:, 0], y - v[:, 0]
    d11, d12, d22 = np.sum(e1 * e1, 1), np.sum(e1 * e2, 1), np.sum(e2 * e2, 1)
    d1, d2 = np.sum(d * e1, 1), np.sum(d * e2, 1)
    det = d11 * d22 - d12 * d12
    return (d22 * d1 - d12 * d2) / det, (d11 * d2 - d12 * d1) / det


def test_table_shape_and_weights():
    """A few triangles get 16 x 16 cells; the triangle's weight is area x mean cell luminance; every cell > 0."""
    scene = _scene(_checker_program(), constant_light=True)
    accel, table = _table(scene)
    cells = table.textured
    assert cells is not None and cells.grid == mesh_emitters.MAX_GRID
    assert len(table.prim) == 4 and np.all(cells.pmf > 0) and np.allclose(cells.pmf.sum(1), 1.0)
    lum = np.array([BRIGHT, DARK]) @ np.full(2, 0.5)             # 4x4 squares of 0.25 m over 1 m: half bright
    const_w = 2 * 0.02 * 3.0                                     # two triangles of 0.02 m^2 at Le = 3
    assert np.isclose(table.total_weight, const_w + 1.0 * lum, rtol=0.02), table.total_weight
    # bright cells against dark ones: (10 + 0.1 x 5.05) / (0.1 + 0.1 x 5.05) = 17 (cells astride an edge: less)
    ratio = cells.pmf.max(1) / cells.pmf.min(1)
    assert np.all(ratio > 10.0), ratio


def test_cells_are_sampled_by_tabulated_pdf_chi_square():
    """1e6 points: the (triangle, cell) histogram against P_j P_c|j, and the position inside each cell uniform
    (4 x 4 sub-cells in (u0, u1)); negative control: the same histogram against uniform cells fails."""
    accel, table = _table(_scene(_checker_program(), constant_light=True))
    cells, g = table.textured, table.textured.grid
    n = 1_000_000
    prim, y, n_y, pdf_area, b1, b2 = mesh_emitters.sample(table, accel, *_u(n, 3), barycentrics=True)
    row = cells.row_of_prim[prim]
    tex = row >= 0
    bb1, bb2 = _barycentrics(accel, prim[tex], y[tex])
    assert np.allclose(bb1, b1[tex], atol=1e-6) and np.allclose(bb2, b2[tex], atol=1e-6)
    u0, u1 = mesh_emitters.unwarp(bb1, bb2)
    i, k = np.minimum((u0 * g).astype(int), g - 1), np.minimum((u1 * g).astype(int), g - 1)
    kept = table.prim[cells.row_of_prim[table.prim] >= 0]
    p_tri = np.diff(np.concatenate([[0.0], table.cdf]))[cells.row_of_prim[table.prim] >= 0]
    assert np.array_equal(cells.row_of_prim[kept], np.arange(len(kept)))
    expected = n * (p_tri[:, None] * cells.pmf).ravel()
    observed = np.bincount(row[tex] * g * g + i * g + k, minlength=expected.size)
    stat, dof = chi2_cells(observed, expected)
    assert stat < chi2_quantile(dof), (stat, dof)
    flat = n * p_tri.sum() * np.full(expected.size, 1.0 / expected.size)        # negative control
    bad, bad_dof = chi2_cells(observed, flat)
    assert bad > chi2_quantile(bad_dof), bad
    # inside a cell: uniform in (u0, u1), which the warp maps to uniform area
    s = 4
    fi = np.minimum(((u0 * g - i) * s).astype(int), s - 1)
    fk = np.minimum(((u1 * g - k) * s).astype(int), s - 1)
    sub = np.bincount(fi * s + fk, minlength=s * s)
    stat2, dof2 = chi2_cells(sub, np.full(s * s, tex.sum() / (s * s)))
    assert stat2 < chi2_quantile(dof2), stat2
    # the reported pdf is the tabulated one, and the BSDF strategy's (from the barycentrics) is the same number
    area = 0.5 * np.linalg.norm(np.cross(*(accel.vertices[prim[tex]][:, c].astype(np.float64)
                                           - accel.vertices[prim[tex]][:, 0] for c in (1, 2))), axis=1)
    want = p_tri[row[tex]] * cells.pmf[row[tex], i * g + k] * g * g / area
    assert np.allclose(pdf_area[tex], want, rtol=1e-9)
    hit = mesh_emitters.pdf_area_at(table, prim, b1, b2)
    agree = np.isclose(hit, pdf_area, rtol=1e-9)
    assert agree.mean() > 0.9999, agree.mean()                 # float32 barycentrics on a cell's edge may differ


def test_area_pdf_integrates_to_one():
    """sum over emitters of the integral of pdf_area over the triangle = 1 (midpoint rule on 256^2 equal-area
    sub-cells of the warp: exact for a pdf constant on the 16^2 cells); removing the G^2 factor breaks it."""
    accel, table = _table(_scene(_checker_program(), constant_light=True))
    q = 256
    u0, u1 = (x.ravel() for x in np.meshgrid((np.arange(q) + 0.5) / q, (np.arange(q) + 0.5) / q, indexing="ij"))
    b1, b2 = mesh_emitters.warp(u0, u1)
    v = accel.vertices[table.prim].astype(np.float64)
    area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    prim = np.repeat(table.prim, q * q)
    pdf = mesh_emitters.pdf_area_at(table, prim, np.tile(b1, len(table.prim)), np.tile(b2, len(table.prim)))
    integral = float(np.sum(pdf.reshape(len(table.prim), -1).mean(axis=1) * area))
    assert abs(integral - 1.0) < 1e-9, integral
    g2 = table.textured.grid ** 2
    tex = np.repeat(table.textured.row_of_prim[table.prim] >= 0, q * q)
    wrong = np.where(tex, pdf / g2, pdf)                           # negative control: no G^2 factor
    assert abs(np.sum(wrong.reshape(len(table.prim), -1).mean(axis=1) * area) - 1.0) > 0.1


def test_no_textured_emitter_table_is_unchanged():
    """Without programs the table is the constant one: same arrays, no cells."""
    scene = _scene(None, constant_light=True)
    accel = Accel(scene.positions, scene.triangles, origin=np.zeros(3))
    a = mesh_emitters.build(accel, scene.material_idx, scene.materials.emission)
    b = mesh_emitters.build(accel, scene.material_idx, scene.materials.emission, scene)
    assert b.textured is None
    for name in ("prim", "cdf", "pdf_area", "radiance", "vertices"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.total_weight == b.total_weight


def test_light_sample_radiance_is_the_programs():
    """Li of a light sample is the checker's value at the drawn point (BRIGHT or DARK), and the selection's
    group weight counts the textured square (its p_mesh > 0 with no constant emitter)."""
    accel, table = _table(_scene(_checker_program()))
    lights = selection.build(table, LightSet.empty(), world_light.build_world(np.zeros(3)), scene_radius=3.0)
    assert lights.p_mesh == 1.0
    n = 20000
    p = np.tile([[0.3, -0.2, 0.0]], (n, 1))
    ls = lights.sample(accel, p, *_u(n, 5))
    source, target = ls.source, ls.target
    y = target
    world = y + accel.origin
    idx = np.floor((world * 4.0 + 1e-6) * 0.999999).astype(int) % 2
    bright = (idx[:, 0] == idx[:, 1]) == (idx[:, 2] == 1)
    assert np.mean(np.isclose(ls.Li[:, 0], np.where(bright, BRIGHT, DARK))) > 0.999   # (target: just off y)
    assert 0.85 < bright.mean() < 0.95      # drawn by luminance: (10 + 0.505) / (10.1 + 2 x 0.505) of the points


def _strategies(scene, camera, spp, seeds):
    """Image means and standard errors of K independent renders per strategy: {name: (mean, se, images)}."""
    out = {}
    for name, kw in (("MIS", {}), ("LIGHT", {"debug": DebugSwitches(strategy="LIGHT")}), ("BSDF", {"use_nee": False})):
        images = []
        for seed in seeds:
            film, _ = render(scene, camera, RenderSettings(samples=spp, max_bounces=0, stratified=False, seed=seed,
                                                           threads=1, **kw))
            images.append(film.mean()[..., 0])
        images = np.array(images)
        means = images.mean(axis=(1, 2))
        out[name] = (means.mean(), means.std(ddof=1) / np.sqrt(len(seeds)), images)
    return out


def _rel_mse(x, ref):
    return float(np.mean((x - ref) ** 2 / (ref ** 2 + 0.01)))


def test_strategies_agree_and_mis_beats_bsdf_only():
    """A floor lit only by the checker square: MIS, light-only and BSDF-only image means agree within z standard
    errors (Welch, Sidak-corrected z); MIS's relMSE against a 512-spp MIS reference is below half of BSDF-only's
    (measured at 8 spp: MIS 0.041, light-only 0.043, BSDF-only 2.82, a ratio of 70; before textured emitters were
    light-sampled, MIS was BSDF-only)."""
    scene = _scene(_checker_program())
    camera = look_at_camera(eye=(0.0, 0.0, 1.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), half_width=1.0,
                            size=(24, 24))
    ref = render(scene, camera, RenderSettings(samples=512, max_bounces=0, seed=99, threads=2))[0].mean()[..., 0]
    res = _strategies(scene, camera, 8, seeds=range(6))
    z = z_quantile()
    names = list(res)
    for a in range(3):
        for b in range(a + 1, 3):
            (ma, sa, _), (mb, sb, _) = res[names[a]], res[names[b]]
            assert abs(ma - mb) < z * np.hypot(sa, sb), (names[a], ma, sa, names[b], mb, sb)
    err = {name: np.mean([_rel_mse(img, ref) for img in res[name][2]]) for name in res}
    assert err["MIS"] < 0.5 * err["BSDF"], err
    assert abs(res["MIS"][0] - ref.mean()) < z * res["MIS"][1] + 0.01 * ref.mean()


def _square_irradiance(half, h):
    """E / L at the point below the centre of a square [-half, half]^2 at height h (Lambert's polygon formula):
    E = L/2 sum_edges theta_e (n . unit(v_e x v_e+1)), n the receiver's normal (up)."""
    v = np.array([[-half, -half, h], [half, -half, h], [half, half, h], [-half, half, h]], np.float64)
    v /= np.linalg.norm(v, axis=1)[:, None]
    w = np.roll(v, -1, axis=0)
    c = np.cross(v, w)
    theta = np.arccos(np.clip(np.sum(v * w, 1), -1, 1))
    return 0.5 * abs(np.sum(theta * c[:, 2] / np.linalg.norm(c, axis=1)))


def _receiver(strategy, backend="AUTO"):
    """(image mean, analytic value, standard error of the mean) of the receiver under the gradient square."""
    half, h = 1.0, 0.5
    scene = _scene(_gradient_program(half), light_half=half, height=h)
    camera = look_at_camera(eye=(0.0, 0.0, 0.3), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), half_width=1e-3,
                            size=(16, 16))
    want = RHO / np.pi * 0.5 * (DARK + BRIGHT) * _square_irradiance(half, h)
    film, _ = render(scene, camera, RenderSettings(samples=256, max_bounces=0, stratified=False, seed=7,
                                                   debug=DebugSwitches(strategy=strategy), threads=2,
                                                   backend=backend))
    img = film.mean()[..., 0]
    return img.mean(), want, np.sqrt(np.sum(film.std_error()[..., 0] ** 2)) / img.size


@pytest.mark.parametrize("strategy", ["MIS", "LIGHT"])
def test_receiver_under_gradient_square_closed_form(strategy, backend):
    """A tiny patch of floor under the centre of a 2 x 2 m square at 0.5 m whose radiance runs linearly 0.1 -> 10
    in x: the odd part integrates to 0 by symmetry, so L_floor = rho / pi x 5.05 x E/L of the square, exactly."""
    mean, want, se = _receiver(strategy)
    assert abs(mean - want) < z_quantile() * se + 1e-4 * want, (mean, want, se)


def test_receiver_closed_form_negative_control(monkeypatch):
    """Light sampling alone with a pdf that forgets the cell's P_c|j G^2 (the uniform-point pdf, points still
    drawn by luminance) overweights the dark side: the closed form must fail. On the NumPy core, which the patch
    reaches (the compiled sampler's twin is held to it row by row: test_kernels_lights.py)."""
    real = mesh_emitters._sample_cell
    monkeypatch.setattr(mesh_emitters, "_sample_cell", lambda *args: real(*args)[:2] + (1.0,))
    mean, want, se = _receiver("LIGHT", backend="NUMPY")
    assert abs(mean - want) > z_quantile() * se + 1e-4 * want, (mean, want, se)
