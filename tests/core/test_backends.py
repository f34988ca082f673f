"""The compiled backend against the NumPy core, render for render (issue 14).

Both backends draw the same random numbers (kernels/sampler.py is the NumPy sampler bit for bit) and evaluate the
same physics per row, so with one seed their images agree to rounding but where a decision (Russian roulette, a
lobe choice) falls the other way on a last-bit difference: almost every pixel equal to 1e-9, and the rest within
the noise. With two different seeds they are independent estimates of one image: a per-pixel z-test at Mitsuba's
99.75 % rule (over a pixel's two estimates and their standard errors) and the image means within 0.5 %.
"""
import numpy as np
import pytest

pytest.importorskip("numba")

from engine_core import LightSet, Materials, RenderSettings, Scene, render
from engine_core.lights.light_set import make_light

from analytic_scenes import closed_box_scene, floor_and_light_scene, furnace_scene, look_at_camera, uv_sphere
from analytic_scenes import veach_scene


def _glass_and_metal_scene():
    """A glass sphere and a rough metal sphere (smooth shading) on a diffuse floor, lit by an emissive panel, a
    point light of some radius, a spot, an area light and a sun, under a grey world."""
    floor = np.array([[-3, -3, 0], [3, -3, 0], [3, 3, 0], [-3, 3, 0]], np.float64)
    panel = np.array([[-0.5, -0.5, 2.5], [0.5, -0.5, 2.5], [0.5, 0.5, 2.5], [-0.5, 0.5, 2.5]], np.float64)
    s1, t1 = uv_sphere(0.5, (-0.6, 0.0, 0.5), 24, 12)
    s2, t2 = uv_sphere(0.5, (0.6, 0.2, 0.5), 24, 12)
    positions = np.concatenate([floor, panel, s1, s2])
    triangles = np.concatenate([[[0, 1, 2], [0, 2, 3], [4, 6, 5], [4, 7, 6]], t1 + 8, t2 + 8 + len(s1)])
    material_idx = np.concatenate([[0, 0, 1, 1], np.full(len(t1), 2), np.full(len(t2), 3)])
    normals = np.zeros((len(triangles), 3, 3))
    for k, (tris, centre) in enumerate(((t1 + 8, (-0.6, 0.0, 0.5)), (t2 + 8 + len(s1), (0.6, 0.2, 0.5)))):
        rows = slice(4 + k * len(t1), 4 + k * len(t1) + len(tris))
        n = positions[tris] - np.asarray(centre)
        normals[rows] = n / np.linalg.norm(n, axis=2, keepdims=True)
    flat = np.cross(positions[triangles[:4, 1]] - positions[triangles[:4, 0]],
                    positions[triangles[:4, 2]] - positions[triangles[:4, 0]])
    normals[:4] = (flat / np.linalg.norm(flat, axis=1, keepdims=True))[:, None, :]
    mats = Materials(albedo=[[0.7, 0.6, 0.5], [0, 0, 0], [0, 0, 0], [0.0, 0.0, 0.0]],
                     emission=[[0, 0, 0], [4, 4, 4], [0, 0, 0], [0, 0, 0]],
                     glass_tint=[[0, 0, 0], [0, 0, 0], [1, 1, 1], [0, 0, 0]], glass_alpha=[0, 0, 0.0, 0],
                     glass_eta=[1.5, 1.5, 1.45, 1.5],
                     metal_f0=[[0, 0, 0], [0, 0, 0], [0, 0, 0], [0.9, 0.6, 0.3]],
                     metal_f90=[[0, 0, 0], [0, 0, 0], [0, 0, 0], [1, 1, 1]], metal_alpha=[0.25, 0.25, 0.25, 0.3])
    m = np.eye(4)
    m[:3, 3] = (1.5, -1.0, 2.0)
    lights = LightSet.concatenate([
        make_light(0, [8.0, 8.0, 8.0], origin=np.array([-1.5, -1.0, 1.5]), radius=0.1),
        make_light(1, [30.0, 20.0, 10.0], world_from_light=m, radius=0.05),
        make_light(3, [2.0, 2.0, 2.0], world_from_light=_pose((0.0, -1.5, 2.0)), size=0.5),
        make_light(2, [1.0, 1.0, 1.0], sun_angle=0.05)])
    return Scene(positions, triangles, material_idx, mats, world_radiance=[0.1, 0.1, 0.12], normals=normals,
                 lights=lights)


def _textured_scene():
    """The glass-and-metal scene with shader programs (kernels/programs.py): the floor's albedo a checker of the
    world position and its normal bumped by a finer checker's height (the Bump node's step is the ray footprint),
    the metal sphere's roughness and colour a gradient across it, its alpha a checker (holes that shadow rays see
    through: transparent shadows) and its coat on the bumped normal (a Coat Normal)."""
    from engine_core.nodes import apply, compile_program, const
    from engine_core.nodes.expr import add, mul
    scene = _glass_and_metal_scene()
    position = apply("input.position", width=3)
    checker = apply("tex.checker", position, const([0.8, 0.7, 0.2], 3), const([0.1, 0.3, 0.6], 3), np.float64(2.0),
                    width=3, output="color")
    height = apply("tex.checker", position, const(1.0, 3), const(0.0, 3), np.float64(5.0), width=1, output="fac")
    normal = apply("bump", 0.7, 0.05, apply("input.normal", width=3), 1.0, height=compile_program({"h": height}),
                   invert=False, width=3)
    floor = compile_program({"albedo": checker, "normal": normal})
    fac = apply("tex.gradient", position, gradient_type="LINEAR")
    holes = apply("tex.checker", position, const(0.0, 3), const(0.7, 3), np.float64(6.0), width=3, output="color")
    metal = compile_program({"metal_alpha": add(mul(fac, const(0.4, 1)), const(0.02, 1)),
                             "metal_f0": add(mul(fac, const([0.1, 0.5, 0.8], 3)), const([0.8, 0.3, 0.1], 3)),
                             "transparent": holes, "coat_normal": normal})
    scene.materials.transparent[3] = 0.7          # the row's own value: the lobe is kept (principled.active_lobes)
    scene.materials.coat[3], scene.materials.coat_tint[3], scene.materials.coat_alpha[3] = 0.6, 0.6, 0.05
    scene.materials.programs = [floor, None, None, metal]
    return scene


def _light_path_scene():
    """The textured scene whose floor reads the Light Path node: its albedo darkens with Ray Depth and on glossy
    rays, and the metal sphere's alpha holes open only to shadow rays (the state through transparent shadows)."""
    from engine_core.nodes import apply, compile_program, const
    from engine_core.nodes.expr import add, mul, sub
    scene = _textured_scene()
    depth = apply("input.light_path", width=1, output="Ray Depth")
    glossy = apply("input.light_path", width=1, output="Is Glossy Ray")
    shadow = apply("input.light_path", width=1, output="Is Shadow Ray")
    length = apply("input.light_path", width=1, output="Ray Length")
    dim = sub(const(1.0, 1), mul(add(mul(depth, const(0.15, 1)), mul(glossy, const(0.3, 1))), const(1.0, 1)))
    floor = compile_program({"albedo": mul(const([0.8, 0.7, 0.5], 3), dim),
                             "specular_tint": mul(const(0.2, 3), mul(length, const(0.1, 1)))})
    metal = compile_program({"metal_f0": const([0.9, 0.6, 0.3], 3), "transparent": mul(const(0.8, 3), shadow)})
    scene.materials.specular_tint[0] = 0.5
    scene.materials.programs = [floor, None, None, metal]
    return scene


def _textured_emitter_scene():
    """A checker-emission panel (a shader program feeds Emission: 10 and 0.1 W sr^-1 m^-2, test_textured_emitters)
    facing down over a diffuse floor, a rough metal sphere that reflects it (the BSDF strategy's hits on its cells,
    MIS-weighted) and a small constant emitter beside it, under a dim world: its light points are drawn from the
    panel's cells in the kernels and lit by the program in NumPy (kernels/path.py)."""
    from test_textured_emitters import _checker_program
    floor = np.array([[-3, -3, 0], [3, -3, 0], [3, 3, 0], [-3, 3, 0]], np.float64)
    panel = np.array([[-0.6, -0.6, 1.6], [0.6, -0.6, 1.6], [0.6, 0.6, 1.6], [-0.6, 0.6, 1.6]], np.float64)
    lamp = panel * [0.15, 0.15, 1.0] + [1.2, 0.0, -0.2]
    sphere, ts = uv_sphere(0.45, (0.3, 0.2, 0.45), 24, 12)
    positions = np.concatenate([floor, panel, lamp, sphere])
    triangles = np.concatenate([[[0, 1, 2], [0, 2, 3], [4, 6, 5], [4, 7, 6], [8, 10, 9], [8, 11, 10]], ts + 12])
    material_idx = np.concatenate([[0, 0, 1, 1, 2, 2], np.full(len(ts), 3)])
    mats = Materials(albedo=[[0.7, 0.6, 0.5], [0, 0, 0], [0, 0, 0], [0, 0, 0]],
                     emission=[[0, 0, 0], [0, 0, 0], [2, 2, 2], [0, 0, 0]],
                     metal_f0=[[0, 0, 0], [0, 0, 0], [0, 0, 0], [0.9, 0.8, 0.6]],
                     metal_f90=[[0, 0, 0], [0, 0, 0], [0, 0, 0], [1, 1, 1]], metal_alpha=[0.25, 0.25, 0.25, 0.2],
                     programs=[None, _checker_program(), None, None])
    return Scene(positions, triangles, material_idx, mats, world_radiance=[0.02, 0.02, 0.03])


def _pose(position):
    m = np.eye(4)
    m[:3, 3] = position
    return m


SCENES = {
    "furnace": (lambda: furnace_scene(0.8), dict(eye=(0, -4, 0), target=(0, 0, 0), half_width=0.3)),
    "closed_box": (lambda: closed_box_scene(0.8, 0.2), dict(eye=(0, 0, 0.2), target=(0, 1, 0.2), half_width=0.8)),
    "floor_light": (lambda: floor_and_light_scene(0.8, 10.0, 0.2), dict(eye=(0, -3, 2), target=(0, 0, 0))),
    "veach": (veach_scene, dict(eye=(0.0, -4.0, 2.5), target=(0, 0.4, 0.6), half_width=0.45)),
    "glass_metal_lights": (_glass_and_metal_scene, dict(eye=(0, -4, 1.5), target=(0, 0, 0.5), half_width=0.5)),
    "textured": (_textured_scene, dict(eye=(0, -4, 1.5), target=(0, 0, 0.5), half_width=0.5)),
    "light_path": (_light_path_scene, dict(eye=(0, -4, 1.5), target=(0, 0, 0.5), half_width=0.5)),
    "textured_emitter": (_textured_emitter_scene, dict(eye=(0, -4, 1.0), target=(0, 0, 0.8), half_width=0.6)),
}


def _render(name, backend, size=(24, 24), **kw):
    make, view = SCENES[name]
    camera = look_at_camera(size=size, **view)
    settings = RenderSettings(backend=backend, threads=1, **{"samples": 16, **kw})
    film, stats = render(make(), camera, settings)
    assert stats.backend == backend, stats.backend_note
    return film, stats


def _same_numbers(a, b, what):
    """Two renders from the same random numbers: equal to 1e-9 but on a few paths a last-bit decision turned."""
    x, y = a.mean(), b.mean()
    assert np.isfinite(x).all() and np.isfinite(y).all()
    close = np.all(np.abs(x - y) <= 1e-9 * np.maximum(1.0, np.abs(y)), axis=-1)
    assert close.mean() >= 0.97, f"{what}: only {close.mean():.3f} of the pixels agree"
    assert abs(x.mean() - y.mean()) <= 0.005 * abs(y.mean()) + 1e-12, what


@pytest.mark.parametrize("name", list(SCENES))
@pytest.mark.parametrize("estimator", ["PATH", "DIRECT", "WHITTED"])
def test_same_seed_same_image(name, estimator):
    numpy_film, _ = _render(name, "NUMPY", estimator=estimator)
    compiled_film, _ = _render(name, "COMPILED", estimator=estimator)
    _same_numbers(compiled_film, numpy_film, f"{name} {estimator}")


def test_textured_emitter_radiance_negative_control(monkeypatch):
    """The compiled backend with its textured emitters' light points left at Li = 1 (the program's Le never
    applied, kernels/path.py) must not pass as the same image (measured: 54 % of pixels agree, the mean 33 % low)."""
    from engine_core.lights import selection
    monkeypatch.setattr(selection.LightTable, "emitter_radiance",
                        lambda self, prim, b1, b2, wo: np.ones((len(prim), 3)))
    numpy_film, _ = _render("textured_emitter", "NUMPY")
    compiled_film, _ = _render("textured_emitter", "COMPILED")
    with pytest.raises(AssertionError):
        _same_numbers(compiled_film, numpy_film, "Li = 1")


ALL_AOVS = ("Depth", "Position", "Normal", "UV", "Object Index", "Material Index", "Emission", "Environment",
            "Diffuse Color", "Glossy Color", "Transmission Color", "Denoising Normal", "Denoising Albedo")


@pytest.mark.parametrize("kw", [dict(bounce_passes=4), dict(aovs=ALL_AOVS), dict(light_samples=3),
                                dict(clamp_direct=0.5, clamp_indirect=0.2), dict(transparent=True),
                                dict(use_nee=False), dict(stratified=False), dict(rr_depth=1, max_bounces=20),
                                dict(error_batches=2)],
                         ids=["bounces", "aovs", "light_samples", "clamp", "transparent", "bsdf_only", "independent",
                              "rr", "batches"])
def test_same_seed_same_image_per_setting(kw):
    a, _ = _render("glass_metal_lights", "NUMPY", **kw)
    b, _ = _render("glass_metal_lights", "COMPILED", **kw)
    _same_numbers(b, a, str(kw))
    assert set(b.passes) == set(a.passes)
    for name in a.passes:
        x, y = b.pass_mean(name), a.pass_mean(name)
        close = np.all(np.abs(x - y) <= 1e-9 * np.maximum(1.0, np.abs(y)), axis=-1)
        assert close.mean() >= 0.97, f"{name}: only {close.mean():.3f} of the pixels agree"
    if kw.get("error_batches"):                        # Std Error: the batch sums agree as the image does
        close = np.abs(b.std_error() - a.std_error()) <= 1e-9 * np.maximum(1.0, a.std_error())
        assert close.all(axis=-1).mean() >= 0.97


def test_backends_agree_statistically():
    """Independent seeds: a per-pixel z-test at 99.75 % (|z| < 3.02) on the difference over its standard error from
    16 independent batches (so z follows Student's t with 15 degrees of freedom: 0.86 % of pixels beyond 3.02 for
    identical estimators; 2 % allowed), and the image means within 0.5 % (about 5 standard errors of their
difference at 512 spp: 0.07 % each, measured)."""
    a, _ = _render("glass_metal_lights", "NUMPY", samples=512, seed=1, error_batches=16)
    b, _ = _render("glass_metal_lights", "COMPILED", samples=512, seed=2, error_batches=16)
    x, y = a.mean(), b.mean()
    se = np.sqrt(a.std_error() ** 2 + b.std_error() ** 2)
    z = np.abs(x - y) / np.maximum(se, 1e-12)
    assert np.mean(z < 3.02) >= 0.98, np.mean(z < 3.02)
    assert abs(x.mean() / y.mean() - 1.0) < 0.005


def test_bit_identical_across_threads_and_slots(monkeypatch):
    """A path's radiance depends on its keys only: 1 or 2 threads, 4096 or 256 live slots refilled from the same
    waves of 16384 paths, the same image bit for bit."""
    import importlib
    render_module = importlib.import_module("engine_core.render")
    ref, _ = _render("glass_metal_lights", "COMPILED", wave_size=4096)
    make, view = SCENES["glass_metal_lights"]
    for kw, refill in ((dict(threads=2, wave_size=4096), 4), (dict(wave_size=256), 64)):
        monkeypatch.setattr(render_module, "REFILL_WAVES", refill)
        film, _ = render(make(), look_at_camera(size=(24, 24), **view),
                         RenderSettings(backend="COMPILED", samples=16, **kw))
        np.testing.assert_array_equal(film.mean(), ref.mean(), err_msg=str(kw))
