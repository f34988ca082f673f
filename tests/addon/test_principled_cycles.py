"""The Principled BSDF at Cycles' albedo: a smooth sphere of Blender's default material shape (base 0.8, Multiscatter
GGX) over a grid of roughness, metallic and Specular IOR Level, in a white furnace and under an area light, rendered
by Kajiya and by the Cycles of the same bpy. The sphere's mean (pixels that see it, by the film alpha) agrees
within 1 % plus noise: the layering of the specular layer over the base and the multiple-scattering energy
compensation of rough metal (single-scattering GGX lost up to 2/3 of a white metal's light)."""
import math

import bpy
import numpy as np
import pytest

from kajiya_testing import lit_sphere_scene, render_cycles, render_to_exr

pytestmark = pytest.mark.usefixtures("backend_module")   # every render here on both backends (conftest.py)

ROUGHNESS = (0.0, 0.25, 0.5, 0.75, 1.0)
RES = 40


def _scene(furnace):
    return lit_sphere_scene("principled", 1.0 if furnace else 0.0, light_energy=None if furnace else 200.0,
                            res=RES, film_transparent=True)


def _set(mat, roughness, metallic, level, coat=0.0, coat_roughness=0.03, coat_tint=(1.0, 1.0, 1.0)):
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Coat Weight"].default_value = coat
    bsdf.inputs["Coat Roughness"].default_value = coat_roughness
    bsdf.inputs["Coat Tint"].default_value = (*coat_tint, 1.0)
    assert bsdf.distribution == 'MULTI_GGX'                  # Blender's default
    bsdf.inputs["Base Color"].default_value = (0.8, 0.8, 0.8, 1.0)
    bsdf.inputs["Roughness"].default_value = roughness
    bsdf.inputs["Metallic"].default_value = metallic
    bsdf.inputs["Specular IOR Level"].default_value = level


def _sphere_mean(img, channel=None):
    seen = img[..., 3] > 0.999
    assert seen.sum() > 0.6 * RES * RES
    return img[seen][:, :3].mean() if channel is None else img[seen][:, channel].mean()


def _compare(scene, mat, cases, tmp_path, cycles_spp, once=None):
    """Rows (roughness, metallic, level, Kajiya / Cycles, noise of that ratio). The noise is measured: each engine
    renders twice with other seeds, and the spread of the two means gives its standard error. ``once``: a name for
    the scene, so that the second backend reuses Cycles' images of each case (render_cycles)."""
    rows = []
    for case in cases:
        _set(mat, *case)
        roughness, metallic, level = case[:3]
        k = []
        for seed in (3, 4):
            scene.render.engine, scene.kajiya.seed = 'KAJIYA', seed
            k.append(_sphere_mean(render_to_exr(scene, tmp_path / "k.exr")))
        key = None if once is None else (__name__, once, tuple(case))
        c = [_sphere_mean(render_cycles(scene, tmp_path / "c.exr", samples=cycles_spp, seed=s, once=key))
             for s in (1, 2)]
        ratio = np.mean(k) / np.mean(c)
        noise = ratio * math.hypot(abs(k[0] - k[1]) / (2 * np.mean(k)), abs(c[0] - c[1]) / (2 * np.mean(c)))
        rows.append((roughness, metallic, level, ratio, noise))
    return rows


def _report(rows):
    return "\n".join(f"r {r} metallic {m} level {lv}: Kajiya/Cycles {q:.4f} ± {se:.4f}" for r, m, lv, q, se in rows)


@pytest.fixture(scope="module")
def furnace(backend_module, kajiya, tmp_path_factory):
    scene, mat = _scene(furnace=True)
    cases = [(r, 0.0, lv) for lv in (0.0, 0.5, 1.0) for r in ROUGHNESS] + [(r, 1.0, 0.5) for r in ROUGHNESS]
    return _compare(scene, mat, cases, tmp_path_factory.mktemp("furnace"), cycles_spp=64, once="furnace")


def test_principled_albedo_matches_cycles_in_a_furnace(furnace):
    """Per-pixel noise is small in a furnace: 1 % is a bias bound, the pixel-mean noise is ~1e-4."""
    bad = [row for row in furnace if abs(row[3] - 1.0) > 0.01 + 3 * row[4]]
    assert not bad, _report(bad)


def test_rough_white_metal_is_not_dark_in_a_furnace(furnace):
    """The single-scattering loss the issue measured (0.334 of Cycles at roughness 1) is gone."""
    metal = {r: q for r, m, lv, q, se in furnace if m == 1.0}
    assert min(metal.values()) > 0.99, metal


def test_default_material_matches_cycles_under_an_area_light(kajiya, tmp_path):
    scene, mat = _scene(furnace=False)
    rows = _compare(scene, mat, [(r, 0.0, 0.5) for r in ROUGHNESS] + [(0.5, 1.0, 0.5)], tmp_path, cycles_spp=128,
                    once="area light")
    bad = [row for row in rows if abs(row[3] - 1.0) > 0.01 + 3 * row[4]]
    assert not bad, _report(bad)
    assert max(row[4] for row in rows) < 0.01, _report(rows)          # the test can see a 1 % bias


def test_negative_control_single_scattering_is_caught(kajiya, tmp_path, monkeypatch):
    """With Kajiya's compensation switched off (Cycles keeps Multiscatter GGX) the same comparison fails."""
    from kajiya.addon.export import materials
    monkeypatch.setattr(materials, "_multiscatter", lambda node: 0.0)
    scene, mat = _scene(furnace=True)
    rows = _compare(scene, mat, [(1.0, 1.0, 0.5)], tmp_path, cycles_spp=16)
    assert rows[0][3] < 0.6, _report(rows)          # measured 0.50: half the light of a rough metal was lost


COATED = [(0.5, 0.0, 0.5, 1.0, 0.03), (0.5, 0.0, 0.5, 1.0, 0.5), (0.3, 1.0, 0.5, 1.0, 0.1), (1.0, 0.0, 0.5, 0.5, 1.0),
          (0.5, 0.0, 0.5, 1.0, 0.03, (0.2, 0.4, 1.0))]


@pytest.mark.parametrize("furnace", (True, False), ids=("furnace", "area_light"))
def test_coat_matches_cycles(kajiya, tmp_path, furnace):
    """A clear coat (weight, roughness, tint) over the default material and over a metal: the image mean within
    2 % of Cycles (the issue's bound for coated scenes; measured on 5.3 0.2-1.2 %, the most at coat roughness 1).
    The Cycles of 4.2 keeps less of a rough coat's light (Kajiya/Cycles 1.016 at coat roughness 0.5, 1.024 at 1;
    Kajiya's coat conserves energy, as 5.x's does): 3 % there. The blue-tinted coat was 1.36x too bright in blue
    when the coat was dropped."""
    scene, mat = _scene(furnace=furnace)
    rows = _compare(scene, mat, COATED, tmp_path, cycles_spp=64 if furnace else 128, once=("coat", furnace))
    bound = 0.03 if bpy.app.version < (4, 3) else 0.02
    bad = [row for row in rows if abs(row[3] - 1.0) > bound + 3 * row[4]]
    assert not bad, _report(bad)
    assert max(row[4] for row in rows) < 0.01, _report(rows)
    _set(mat, *COATED[-1])                                                  # the tinted coat, blue channel alone
    scene.render.engine = 'KAJIYA'
    blue_k = _sphere_mean(render_to_exr(scene, tmp_path / "k.exr"), 2)
    blue_c = _sphere_mean(render_cycles(scene, tmp_path / "c.exr", samples=64, seed=1,
                                        once=(__name__, "blue coat", furnace)), 2)
    assert abs(blue_k / blue_c - 1.0) < 0.02, (blue_k, blue_c)
