"""Every Blender light type rendered by Kajiya (F12 through bpy) against Cycles references of the same .blend
(tests/refs/make_refs.py: 16 seeds x 256 spp), in absolute radiance: image mean within 2 %, and per pixel."""
from statistics import NormalDist

import numpy as np
import pytest

from kajiya_testing import REPO, render_to_exr
from references import read_reference

pytestmark = pytest.mark.usefixtures("backend")   # every render here on both backends (conftest.py)

SCENES = ["light_point", "light_point_soft", "light_spot", "light_sun", "light_area_rect", "light_area_disk",
          "light_area_spread"]


def _reference(name):
    ref = read_reference(REPO / "tests" / "refs" / f"{name}_cycles.exr")
    return ref.mean, ref.stderr


@pytest.mark.parametrize("name", SCENES)
def test_light_type_matches_cycles(open_scene, tmp_path, name):
    scene, _ = open_scene(name)
    scene.render.engine = 'KAJIYA'
    scene.kajiya.samples = 64
    kaj = render_to_exr(scene, tmp_path / f"{name}.exr")[..., :3]
    ref, ref_se = _reference(name)
    ratio = kaj.mean(axis=(0, 1)) / ref.mean(axis=(0, 1))
    assert np.all(np.abs(ratio - 1.0) < 0.02), ratio

    # per pixel: z-test with Kajiya's own standard error (the core's film) and the reference's, Šidák-corrected,
    # >= 99.75 % of pixels pass (Mitsuba's rule)
    import bpy
    from kajiya.addon.export import export_scene
    from kajiya.engine_core import render
    core_scene, camera, _ = export_scene(bpy.context.evaluated_depsgraph_get(), *kaj.shape[1::-1])
    film, _ = render(core_scene, camera, scene.kajiya.to_core(scene))
    est, se = film.mean(), film.std_error()
    alpha = 1.0 - (1.0 - 0.01) ** (1.0 / est.size)
    z_crit = NormalDist().inv_cdf(1.0 - alpha / 2.0)
    # floor: 1e-4 of the image maximum. At the rim of the spread light's cone a pixel sees only a sliver of the
    # light, which uniform light sampling rarely hits at 64 spp; its sample variance reads 0 (measured: unbiased,
    # the 1024-spp image mean is 1.00003 x the closed form, but such pixels hold 2e-6..1e-4 of the maximum)
    floor = 1e-4 * ref.max()
    z = np.abs(est - ref) / np.sqrt(se ** 2 + ref_se ** 2 + floor ** 2)
    assert np.mean(np.all(z < z_crit, axis=2)) >= 0.9975, np.mean(np.all(z < z_crit, axis=2))
