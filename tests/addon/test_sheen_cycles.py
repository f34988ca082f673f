"""Cycles' microfiber sheen on the Principled BSDF, Kajiya against the Cycles of the same bpy.

A smooth sphere (base blue 0.1/0.2/0.5, Specular IOR Level 0.5, sheen weight 1, tint white, sheen roughness 0.3 and
0.8) in a white furnace and under an area light, full path tracing: other scenes than the table's fitting data
(tools/make_sheen_table.py measured a bare Sheen BSDF under delta suns, direct light only), so the layering of the
sheen over the specular layer and the base, the area light and the indirect bounces are all under test. Kajiya
passes when the sphere's mean is within 2 % of Cycles' and, per pixel, relMSE(Kajiya 64 spp, Cycles 1024 spp) is
within 2x Cycles' own 64-spp relMSE (TESTING.md F), relMSE = mean((x - r)² / (r² + 0.01)).
"""

import pytest

from kajiya_testing import lit_sphere_scene, noise_floor_renders, rel_mse

pytestmark = pytest.mark.usefixtures("backend")   # every render here on both backends (conftest.py)

RES = 40
BASE = (0.1, 0.2, 0.5)


def _scene(furnace):
    # the light behind and above the sphere, to its side: the sheen's grazing rim lights up
    return lit_sphere_scene("sheen", 1.0 if furnace else 0.0, light_energy=None if furnace else 300.0,
                            light_location=(1.8, 1.5, 1.5), light_rotation=(-50.0, 45.0, 0.0), res=RES,
                            film_transparent=True)


def _set(mat, roughness, weight=1.0):
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (*BASE, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.5
    bsdf.inputs["Sheen Weight"].default_value = weight
    bsdf.inputs["Sheen Roughness"].default_value = roughness
    bsdf.inputs["Sheen Tint"].default_value = (1.0, 1.0, 1.0, 1.0)


def _compare(scene, tmp_path):
    """(mean ratio Kajiya / Cycles reference, relMSE Kajiya, relMSE Cycles 64 spp) on the sphere's pixels."""
    ref, cyc, kaj = noise_floor_renders(scene, tmp_path, ref_seed=1, seed=2)
    seen = ref[..., 3] > 0.999
    assert seen.sum() > 0.6 * RES * RES
    ref, cyc, kaj = (img[seen][:, :3] for img in (ref, cyc, kaj))
    return kaj.mean() / ref.mean(), rel_mse(kaj, ref), rel_mse(cyc, ref)


CASES = [(furnace, r) for furnace in (True, False) for r in (0.3, 0.8)]


@pytest.mark.parametrize("furnace, roughness", CASES,
                         ids=[f"{'furnace' if f else 'area'}-r{r}" for f, r in CASES])
def test_principled_sheen_matches_cycles(kajiya, tmp_path, furnace, roughness):
    scene, mat = _scene(furnace)
    _set(mat, roughness)
    ratio, k_err, c_err = _compare(scene, tmp_path)
    assert abs(ratio - 1.0) < 0.02, (ratio, k_err, c_err)
    assert k_err <= 2.0 * c_err + 1e-5, (ratio, k_err, c_err)


def test_negative_control_dropping_the_sheen_is_caught(kajiya, tmp_path, monkeypatch):
    """With Kajiya's sheen dropped (Cycles keeps it) the same comparison fails: the test can see the sheen."""
    from kajiya.addon.export import materials
    real = materials._principled_closure
    monkeypatch.setattr(materials, "_principled_closure", lambda *a, **kw: real(*a, **{**kw, "sheen": 0.0}))
    scene, mat = _scene(furnace=False)
    _set(mat, 0.8)
    ratio, k_err, c_err = _compare(scene, tmp_path)
    assert abs(ratio - 1.0) > 0.05 and k_err > 2.0 * c_err, (ratio, k_err, c_err)


def test_sheen_bsdf_node_in_a_furnace(kajiya, tmp_path):
    """The standalone Sheen BSDF (Microfiber, white, roughness 0.5) alone: its albedo, sphere mean within 2 %."""
    scene, mat = _scene(furnace=True)
    nodes = mat.node_tree.nodes
    sheen = nodes.new("ShaderNodeBsdfSheen")
    sheen.distribution = 'MICROFIBER'
    sheen.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    sheen.inputs["Roughness"].default_value = 0.5
    output = next(n for n in nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    mat.node_tree.links.new(sheen.outputs[0], output.inputs["Surface"])
    ratio, k_err, c_err = _compare(scene, tmp_path)
    assert abs(ratio - 1.0) < 0.02, (ratio, k_err, c_err)
    assert k_err <= 2.0 * c_err + 1e-5, (ratio, k_err, c_err)
